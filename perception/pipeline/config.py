"""Settings of the pipeline: :class:`PerceptionConfig` and the assumed navigation errors
(:class:`NavigationNoise`)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from perception.distance.classical import ClassicalDistanceConfig
from perception.tracking import TrackManagerConfig
from perception.validation import Config, ConfigError, option


@dataclass(frozen=True)
class NavigationNoise(Config):
    """What the pipeline assumes about its own navigation errors (1σ, white noise and bias together)."""

    horizontal_std: float = option(1.5, ge=0, doc="GNSS σ per horizontal axis (m)")
    vertical_std: float = option(3.0, ge=0, doc="GNSS σ of the altitude (m)")
    roll_std_deg: float = option(0.5, ge=0, doc="attitude σ of roll (deg)")
    pitch_std_deg: float = option(0.5, ge=0, doc="attitude σ of pitch (deg)")
    yaw_std_deg: float = option(1.58, ge=0, doc="attitude σ of yaw (deg): noise 1.5° ⊕ bias 0.5°")
    gnss_bias_model: str = option("random_walk", choices=("none", "random_walk", "gauss_markov"),
                                  doc="how the GNSS bias (part of horizontal_std/vertical_std, which no fix "
                                      "reveals) moves: the own filter's error covariance follows it")
    gnss_bias_walk_horizontal: float = option(0.05, ge=0, doc="random-walk σ per horizontal axis (m/√s)")
    gnss_bias_walk_vertical: float = option(0.1, ge=0, doc="random-walk σ of the altitude (m/√s)")
    gnss_bias_std_horizontal: float = option(0.0, ge=0, doc="initial (random_walk) / steady-state (gauss_markov) "
                                                            "σ per horizontal axis (m), inside horizontal_std")
    gnss_bias_std_vertical: float = option(0.0, ge=0, doc="same for the altitude (m), inside vertical_std")
    gnss_bias_time_constant_s: float = option(60.0, gt=0, doc="gauss_markov correlation time (s)")

    PRESETS = {
        "ideal": {"horizontal_std": 0.0, "vertical_std": 0.0, "roll_std_deg": 0.0, "pitch_std_deg": 0.0,
                  "yaw_std_deg": 0.0, "gnss_bias_model": "none", "gnss_bias_walk_horizontal": 0.0,
                  "gnss_bias_walk_vertical": 0.0},
        "rtk": {"horizontal_std": 0.01, "vertical_std": 0.02, "roll_std_deg": 0.1, "pitch_std_deg": 0.1,
                "yaw_std_deg": 0.32, "gnss_bias_walk_horizontal": 0.001, "gnss_bias_walk_vertical": 0.002},
        "consumer": {},
    }

    def validate(self) -> None:
        for bias, total in (("gnss_bias_std_horizontal", "horizontal_std"), ("gnss_bias_std_vertical", "vertical_std")):
            if getattr(self, bias) > getattr(self, total):
                raise ConfigError(bias, f"{getattr(self, bias)!r} is not allowed; expected <= {total} "
                                        f"({getattr(self, total)!r}), which includes it")

    @property
    def gnss_bias_cov0(self) -> np.ndarray:
        """Covariance (ENU, m²) of the GNSS bias at the first fix (zero without a bias model)."""
        if self.gnss_bias_model == "none":
            return np.zeros((3, 3))
        return np.diag([self.gnss_bias_std_horizontal**2, self.gnss_bias_std_horizontal**2,
                        self.gnss_bias_std_vertical**2])

    @property
    def gnss_white_cov(self) -> np.ndarray:
        """Covariance (ENU, m²) of a fix's fresh noise: :attr:`position_cov` less the bias's part."""
        return np.maximum(self.position_cov - self.gnss_bias_cov0, 1e-6 * np.eye(3))

    def gnss_bias_step(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """How the bias moves over ``dt`` s: b ← φ·b + n, per axis (φ, var n)."""
        if self.gnss_bias_model == "random_walk":
            walk = np.array([self.gnss_bias_walk_horizontal] * 2 + [self.gnss_bias_walk_vertical])
            return np.ones(3), walk * walk * dt
        if self.gnss_bias_model == "gauss_markov":
            phi = math.exp(-dt / self.gnss_bias_time_constant_s)
            return np.full(3, phi), np.diag(self.gnss_bias_cov0) * (1.0 - phi * phi)
        return np.ones(3), np.zeros(3)

    @property
    def position_cov(self) -> np.ndarray:
        """GNSS covariance (ENU, m²), floored so it stays positive definite."""
        h2, v2 = max(self.horizontal_std**2, 1e-6), max(self.vertical_std**2, 1e-6)
        return np.diag([h2, h2, v2])

    @property
    def attitude_var(self) -> np.ndarray:
        """(roll, pitch, yaw) variances (rad²)."""
        return np.radians([self.roll_std_deg, self.pitch_std_deg, self.yaw_std_deg]) ** 2


GROUND_POINTING_STD_DEG = 0.051
"""σ of the default ground camera's encoders: a 0.05° per-episode bias and 0.01° of noise (cuav_env's
GroundCameraConfig, whose data sheet the env hands the pipeline)."""


@dataclass(frozen=True)
class PerceptionConfig(Config):
    """Settings of :class:`Perception`; presets ``default`` (camera + radar), ``camera_only``, ``radar_only``."""

    tracker: TrackManagerConfig = option(default_factory=TrackManagerConfig, doc="track management")
    accel_std: float | None = option(8.0, gt=0, doc="target white-noise acceleration σ (m/s²), replacing "
                                                    "tracker.kalman.accel_std; None keeps the tracker's")
    motion: str | None = option("imm", choices=("cv", "imm", None),
                                doc="the tracker's motion model, replacing tracker.kalman.motion: 'imm' (constant "
                                    "velocity + hover), 'cv'; None keeps the tracker's")
    distance: ClassicalDistanceConfig = option(default_factory=ClassicalDistanceConfig,
                                               doc="classical range, used when no DistanceEstimator is given")
    navigation: NavigationNoise = option(default_factory=NavigationNoise, doc="assumed navigation errors")
    use_camera: bool = option(True, doc="fuse camera detections")
    use_radar: bool = option(True, doc="fuse radar detections")
    angle_model: str = option("exact", choices=("exact", "approx"), doc="pinhole angles or the published "
                                                                         "linear approximation")
    conversion: str = option("jacobian", choices=("jacobian", "unscented"), doc="(r, az, el) -> xyz covariance")
    use_aim_point: bool = option(True, doc="measure the angles at the estimator's aim point (where the target's "
                                           "centre of mass images) when it gives one, not at the box centre")
    center_abs_std_px: float = option(1.0, ge=0, doc="fixed σ of the box centre (px)")
    center_rel_std: float = option(0.05, ge=0, le=1, doc="σ of the box centre as a fraction of the box size")
    aim_abs_std_px: float = option(0.5, ge=0, doc="fixed σ of the aim point (px); fitted to the aim head's error "
                                                 "by box width (cuav evaluate perception, distance.aim)")
    aim_rel_std: float = option(0.04, ge=0, le=1, doc="σ of the aim point as a fraction of the box size")
    min_confidence: float = option(0.1, ge=0, le=1, doc="detections below this confidence are dropped")
    confirm_confidence: float = option(0.38, ge=0, le=1,
                                       doc="mean confidence a camera track needs to be trusted")
    confidence_window: int = option(15, ge=1, doc="detections averaged for the track confidence")
    cue_min_updates: int = option(2, ge=1, doc="radar updates that make a track trusted / a usable cue")
    max_range_m: float = option(1000.0, gt=0, doc="camera measurements beyond this range are dropped (m)")
    orient_by_prediction: bool = option(True, doc="shape a camera measurement's covariance along the line of "
                                                   "sight to the predicted track (halves the short-range bias of "
                                                   "fusing long thin ellipsoids with noisy directions)")
    orient_gate_deg: float = option(3.0, gt=0, le=90, doc="largest angle to a track's prediction for that (deg)")
    radar_range_priority: float = option(3.0, ge=1, doc="factor on the camera range σ of a radar-supported track "
                                                          "before its range is calibrated (shared camera bias)")
    range_correlated_share: float = option(0.0, ge=0, lt=1, doc="share of the camera range variance that persists "
                                           "over frames (one target's learned-range error): booked per track as a "
                                           "consider state (tracking/kalman.py); 0: all of it fresh every frame")
    range_correlation_time_s: float = option(1.37, gt=0, doc="time constant of that persisting part (s); the shipped "
                                             "error model's fit: 0.976 per 1/30 s frame")
    range_calibration: bool = option(False, doc="learn each track's camera range scale from radar-ranged frames "
                                                "(experimental: lets the camera range dominate again)")
    calibration_window: int = option(90, ge=1, doc="frames averaged by the range calibration (~3 s at 30 Hz)")
    calibration_min_samples: int = option(15, ge=1, doc="frames before the calibrated scale is used")
    calibration_max_rel_std: float = option(0.1, gt=0, doc="track range σ / range needed for a calibration frame")
    calibration_radar_age_s: float = option(1.0, gt=0, doc="a calibration frame needs a radar update this recent (s)")
    calibrated_range_rel_std: float = option(0.08, gt=0, doc="σ / range of the calibrated range's residual bias "
                                                              "(look changes)")
    coverage_min_width_px: float = option(6.0, ge=0, doc="a track predicted narrower than this in the image "
                                                          "does not count a camera miss (px)")
    use_ground_camera: bool = option(True, doc="fuse a ground pan-tilt camera's detections when it sends any")
    use_teammates: bool = option(True, doc="fuse other observers' camera measurements when they send any")
    ground_pointing_std_deg: float = option(GROUND_POINTING_STD_DEG, ge=0,
                                            doc="assumed σ of the ground camera's pan and tilt encoders, bias and "
                                                "noise together (deg; the default head's data sheet); the bias is "
                                                "treated as white like the rest, so after many frames the track's "
                                                "across-line σ is optimistic")
    ground_position_std_m: float = option(0.05, ge=0, doc="assumed σ of the ground camera's surveyed position (m)")
    ground_payload: bool = option(True, doc="score the ground camera's crops with the payload classifier too")
    ground_confirm_deg: float | None = option(0.5, gt=0, doc="a ground-camera detection is used only when one of "
                                                             "the camera's previous frame lay within this angle of "
                                                             "it (deg; false alarms do not repeat, a target moves "
                                                             "a fraction of a degree per frame); None: every one")
    ground_confirm_s: float = option(0.25, gt=0, doc="the previous frame for that is at most this old (s)")
    designation_gate_m: float = option(15.0, gt=0, doc="after Perception.designate: how far (m) a track may be "
                                                        "from the designated intruder's expected position to be "
                                                        "reported as it")
    designation_gate_speed_m_s: float = option(10.0, ge=0, doc="the gate's growth (m per s since the designated "
                                                                "intruder's last reported state)")
    designation_gate_max_m: float = option(150.0, gt=0, doc="the gate's cap (m)")
    own_filter: bool = option(True, doc="filter the GNSS fixes into an own-position estimate")
    own_position_error: str = option("camera", choices=("camera", "radar"),
                                     doc="where the own-position uncertainty is booked: 'radar' (tracks live in "
                                         "the frame of the own estimate) or 'camera' (SPEC §4, true world frame)")
    own_accel_std: float = option(3.0, gt=0, doc="σ of the observer's acceleration in the own filter (m/s²)")
    payload_forgetting: float = option(0.95, gt=0, le=1, doc="λ of the payload log-odds accumulation")

    PRESETS = {
        "default": {},
        "camera_only": {"use_radar": False},
        "radar_only": {"use_camera": False},
    }

    def validate(self) -> None:
        if self.designation_gate_max_m < self.designation_gate_m:
            raise ConfigError("designation_gate_max_m", f"{self.designation_gate_max_m!r} is not allowed; expected "
                                                        f">= designation_gate_m ({self.designation_gate_m!r})")
        if self.range_calibration and self.range_correlated_share > 0:
            raise ConfigError("range_correlated_share", f"{self.range_correlated_share!r} is not allowed with "
                                                        "range_calibration True, which books the shared range bias "
                                                        "its own way; set one of them")
        if not (self.use_camera or self.use_radar):
            raise ConfigError("use_camera", "False is not allowed together with use_radar False; "
                                            "enable at least one sensor")
