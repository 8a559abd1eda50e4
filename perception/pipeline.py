"""Perception: camera detections + navigation readings + radar detections -> tracks (DESIGN step 5–7).

Per camera frame :meth:`Perception.update` takes the frame's detections, the observer's
*measured* navigation at the frame's time (:class:`NavSample`: GNSS position, roll/pitch/yaw;
never the truth), the camera intrinsics and its mount on the body, and optionally the radar
detections that arrived with it. For each detection it

1. gates: confidence below ``min_confidence`` is dropped, as is a range beyond ``max_range_m``;
2. measures (range, azimuth, elevation) in the camera frame: angles from the box centre
   (:mod:`perception.angles`, exact pinhole or the published approximation), range and σ from a
   pluggable :class:`DistanceEstimator` (the classical focal-length method by default; the learned
   regressor later), angle σ from a pixel error model;
3. maps it into the world through the measured pose with the navigation noise folded into R
   (:func:`perception.tracking.camera_measurement`: attitude σ at the measured attitude, the
   own-position σ);
4. feeds the :class:`~perception.tracking.TrackManager` as one scan, counting a miss only for
   tracks the camera could have seen (in the image, in front, predicted box at least
   ``coverage_min_width_px`` wide).

Radar detections (world-frame :class:`~perception.tracking.PositionMeasurement`, ``source='radar'``)
are further scans of the same manager, so camera and radar fuse in one track.

**Fusing a good angle with a poor range.** A camera measurement is a long thin ellipsoid: σ of a
few centimetres across the line of sight, metres along it. Three choices keep the constant-velocity
tracker honest with it (each measured on the tracking evaluation, see ``cuav evaluate tracking``):

* ``orient_by_prediction``: the covariance is laid along the line of sight to the track's
  prediction, not along the measured (noisy) one. A Cartesian filter fusing long thin ellipsoids
  whose directions jitter with the attitude noise pulls the range towards the camera, the more the
  longer the ellipsoids (1.5° attitude noise, default classical σ, 27 m: −5 % range; with a 75 %
  range σ: −50 %); laying them along the predicted line of sight removes about half of it.
* ``radar_range_priority``: the classical range error is mostly a bias shared by every frame (the
  assumed target width), so for a radar-supported track the camera range σ is multiplied by this
  factor; otherwise 30 biased camera ranges a second out-vote 5 radar ranges. (``range_calibration``
  instead learns each track's range scale from radar-ranged frames; it lets the camera range dominate
  again and is off by default.)
* ``accel_std`` (4 m/s², above the filter's 2 m/s² default): with the range weakly measured, a
  too-smooth motion model lets the track's range variance collapse while the observer flies past the
  target (bearings-only triangulation with biased bearings), after which radar returns fail the gate.

**Own position.** GNSS fixes given to :meth:`Perception.add_fix` and, when available, velocity
measurements given to :meth:`Perception.add_velocity` feed a small constant-velocity filter of the
observer's own position (:class:`OwnStateFilter`, ``own_filter``; a real autopilot's navigation
filter does the same with GNSS Doppler and inertial data). Velocity aiding makes it smooth, so its
error drifts slowly instead of jumping with each fix. Camera measurements are placed from that
estimate and target positions relative to the observer are taken against it; without fixes the
frame's :class:`NavSample` position is used with the configured GNSS σ. The own-position error is
common to every camera measurement, so where it is booked matters (``own_position_error``):

* ``"camera"`` (default, SPEC §4 as published): camera measurements carry the own-position
  covariance and the track lives in the true world frame.
* ``"radar"``: the track lives in the frame of the own-position estimate; camera measurements carry
  only their own errors and radar measurements get the own-position covariance added. Early jumps of
  the own estimate then break camera gating; slightly worse angles in the evaluation.

**False detections.** Three layers: the tracker's M-of-N confirmation and gating (random false
alarms never line up), a per-detection confidence gate, and a track-level confidence test (SPEC §3
future work): a camera-built track is *trusted* only when the mean detector confidence of its last
``confidence_window`` detections is at least ``confirm_confidence``, or when radar supports it
(``cue_min_updates`` radar updates). Persistent clutter (a bird, a bright roof edge) forms a
confirmed track in the tracker but, detected with low confidence, is never reported. Confidence is
used as a gate, not as a weight on R: a detector's confidence says whether the box is a drone, not
how well it is placed.

**Payload belief.** An optional :class:`PayloadClassifier` scores the crop of each detection
associated with a track; the track's belief is the log-odds sum ``L <- λ·L + logit(p)`` with the
forgetting factor λ = ``payload_forgetting``, reported as ``sigmoid(L)``. Without a classifier (or
crops) the belief stays 0.5.

This module imports neither ``cuav_env`` nor ``policies``: it runs on real camera data as well.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from perception.angles import approx_pixel_to_angles, pixel_to_angles
from perception.camera_model import Intrinsics
from perception.distance.classical import ClassicalDistance, ClassicalDistanceConfig
from perception.geometry import Mount, Pose
from perception.tracking import (
    PositionMeasurement,
    Track,
    TrackManager,
    TrackManagerConfig,
    camera_measurement,
    process_noise,
)
from perception.types import Detection
from perception.validation import Config, ConfigError, option

__all__ = [
    "CameraObservation",
    "DistanceEstimator",
    "NavSample",
    "NavigationNoise",
    "OwnStateFilter",
    "PayloadClassifier",
    "Perception",
    "PerceptionConfig",
    "PerceptionResult",
    "TargetEstimate",
]

_P_CLIP = 1e-3


@runtime_checkable
class DistanceEstimator(Protocol):
    """Range to a detected target: ``estimate(det, crop or None, intrinsics) -> (range_m, sigma_m)``."""

    def estimate(self, det: Detection, crop: np.ndarray | None, intr: Intrinsics) -> tuple[float, float]: ...


@runtime_checkable
class PayloadClassifier(Protocol):
    """Loaded/unloaded classifier on a detection crop: ``prob_loaded(crop) -> P(loaded)`` in [0, 1]."""

    def prob_loaded(self, crop: np.ndarray) -> float: ...


@dataclass(frozen=True)
class NavigationNoise(Config):
    """What the pipeline assumes about its own navigation errors (1σ, white noise and bias together)."""

    horizontal_std: float = option(1.5, ge=0, doc="GNSS σ per horizontal axis (m)")
    vertical_std: float = option(3.0, ge=0, doc="GNSS σ of the altitude (m)")
    roll_std_deg: float = option(0.5, ge=0, doc="attitude σ of roll (deg)")
    pitch_std_deg: float = option(0.5, ge=0, doc="attitude σ of pitch (deg)")
    yaw_std_deg: float = option(1.58, ge=0, doc="attitude σ of yaw (deg): noise 1.5° ⊕ bias 0.5°")

    PRESETS = {
        "ideal": {"horizontal_std": 0.0, "vertical_std": 0.0, "roll_std_deg": 0.0, "pitch_std_deg": 0.0,
                  "yaw_std_deg": 0.0},
        "rtk": {"horizontal_std": 0.01, "vertical_std": 0.02, "roll_std_deg": 0.1, "pitch_std_deg": 0.1,
                "yaw_std_deg": 0.32},
        "consumer": {},
    }

    @property
    def position_cov(self) -> np.ndarray:
        """GNSS covariance (ENU, m²), floored so it stays positive definite."""
        h2, v2 = max(self.horizontal_std**2, 1e-6), max(self.vertical_std**2, 1e-6)
        return np.diag([h2, h2, v2])

    @property
    def attitude_var(self) -> np.ndarray:
        """(roll, pitch, yaw) variances (rad²)."""
        return np.radians([self.roll_std_deg, self.pitch_std_deg, self.yaw_std_deg]) ** 2


@dataclass(frozen=True)
class PerceptionConfig(Config):
    """Settings of :class:`Perception`; presets ``default`` (camera + radar), ``camera_only``, ``radar_only``."""

    tracker: TrackManagerConfig = option(default_factory=TrackManagerConfig, doc="track management")
    accel_std: float | None = option(4.0, gt=0, doc="target white-noise acceleration σ (m/s²), replacing "
                                                    "tracker.kalman.accel_std; None keeps the tracker's")
    distance: ClassicalDistanceConfig = option(default_factory=ClassicalDistanceConfig,
                                               doc="classical range, used when no DistanceEstimator is given")
    navigation: NavigationNoise = option(default_factory=NavigationNoise, doc="assumed navigation errors")
    use_camera: bool = option(True, doc="fuse camera detections")
    use_radar: bool = option(True, doc="fuse radar detections")
    angle_model: str = option("exact", choices=("exact", "approx"), doc="pinhole angles or the published "
                                                                         "linear approximation")
    conversion: str = option("jacobian", choices=("jacobian", "unscented"), doc="(r, az, el) -> xyz covariance")
    center_abs_std_px: float = option(1.0, ge=0, doc="fixed σ of the box centre (px)")
    center_rel_std: float = option(0.05, ge=0, le=1, doc="σ of the box centre as a fraction of the box size")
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
        if not (self.use_camera or self.use_radar):
            raise ConfigError("use_camera", "False is not allowed together with use_radar False; "
                                            "enable at least one sensor")


@dataclass(frozen=True, eq=False)
class NavSample:
    """The observer's measured navigation at time ``t``: body position (world ENU, m) and attitude (rad)."""

    t: float
    position: np.ndarray
    roll: float
    pitch: float
    yaw: float

    def __post_init__(self) -> None:
        p = np.asarray(self.position, dtype=float).reshape(-1)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ValueError(f"NavSample.position: {self.position!r} is not allowed; expected 3 finite numbers (m)")
        for name in ("t", "roll", "pitch", "yaw"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float | np.floating) or not math.isfinite(v):
                raise ValueError(f"NavSample.{name}: {v!r} is not allowed; expected a finite number")
        object.__setattr__(self, "position", p)

    @classmethod
    def from_reading(cls, reading: Any, t: float | None = None) -> NavSample:
        """From any object with ``position_world_estimate``, ``roll``, ``pitch``, ``yaw`` and ``t_stamp``."""
        try:
            return cls(float(reading.t_stamp if t is None else t), reading.position_world_estimate,
                       float(reading.roll), float(reading.pitch), float(reading.yaw))
        except AttributeError as err:
            raise ValueError(f"reading: {type(reading).__name__} is not allowed; expected a navigation reading "
                             f"with position_world_estimate, roll, pitch, yaw, t_stamp ({err})") from None


@dataclass(frozen=True, eq=False)
class CameraObservation:
    """One detection converted to a measurement: camera-frame (range, az, el) and covariance as used, the
    world :class:`PositionMeasurement`, the id of the track it updated (None: none), the range scale
    applied by the online calibration (1: none; the estimator's own range is ``rae[0] / range_scale``),
    and the measured camera position and unit line of sight (world)."""

    detection: Detection
    rae: np.ndarray
    cov_rae: np.ndarray
    measurement: PositionMeasurement
    track_id: int | None = None
    range_scale: float = 1.0
    camera_position: np.ndarray | None = None
    direction: np.ndarray | None = None

    @property
    def uncalibrated_position(self) -> np.ndarray:
        """World position from the distance estimator's own range (no calibration)."""
        assert self.camera_position is not None and self.direction is not None
        return self.camera_position + self.direction * (float(self.rae[0]) / self.range_scale)


@dataclass(frozen=True, eq=False)
class TargetEstimate:
    """The belief about one target at time ``t``: world position/velocity, 6x6 covariance, and where it came from.

    ``confirmed`` is False for a radar cue (a tentative radar track); ``in_view`` says a detection
    was associated with the track in the latest camera frame (``detection``); ``last_camera`` is
    the latest camera measurement of the track (any frame).
    """

    t: float
    track_id: int
    position: np.ndarray
    velocity: np.ndarray
    covariance: np.ndarray
    source: str
    confirmed: bool
    in_view: bool
    detection: Detection | None
    payload_prob: float
    last_camera: CameraObservation | None


@dataclass(eq=False)
class PerceptionResult:
    """What one :meth:`Perception.update` produced: converted detections, dropped ones, trusted tracks."""

    t: float
    observations: list[CameraObservation] = field(default_factory=list)
    rejected: list[Detection] = field(default_factory=list)
    tracks: list[Track] = field(default_factory=list)
    best: Track | None = None


@dataclass(eq=False)
class _TrackInfo:
    confidences: deque
    payload_logodds: float = 0.0
    payload_n: int = 0
    last_camera: CameraObservation | None = None
    last_camera_t: float = -math.inf
    last_radar_t: float = -math.inf
    log_scale: float = 0.0  # log(true range / estimator range), learnt from radar-ranged frames
    scale_n: int = 0


def _logit(p: float) -> float:
    p = min(max(float(p), _P_CLIP), 1.0 - _P_CLIP)
    return math.log(p / (1.0 - p))


class OwnStateFilter:
    """The observer's own position and velocity (world ENU): a CV Kalman filter fed by GNSS fixes and,
    when available, velocity measurements (the autopilot's GNSS-Doppler/inertial velocity).

    Velocity aiding makes the position estimate smooth (its error then drifts slowly with the GNSS
    bias instead of jumping with every fix), which is what keeps relative positions consistent.
    A fix stamped before the filter's time is moved forward along the estimated velocity.
    """

    def __init__(self, accel_std: float = 3.0, init_speed_std: float = 5.0):
        self.accel_std = accel_std
        self.init_speed_std = init_speed_std
        self.x: np.ndarray | None = None
        self.P = np.eye(6)
        self.t = -math.inf

    @property
    def initialized(self) -> bool:
        """Whether a first fix has arrived."""
        return self.x is not None

    def _predict(self, t: float) -> None:
        dt = t - self.t
        if dt <= 0 or self.x is None:
            return
        F = np.eye(6)
        F[:3, 3:] = dt * np.eye(3)
        self.x = F @ self.x
        self.P = F @ self.P @ F.T + process_noise(dt, self.accel_std)
        self.t = t

    def _update(self, H: np.ndarray, z: np.ndarray, R: np.ndarray) -> None:
        assert self.x is not None
        S = H @ self.P @ H.T + R
        K = self.P @ H.T @ np.linalg.inv(S)
        self.x = self.x + K @ (z - H @ self.x)
        self.P = (np.eye(6) - K @ H) @ self.P
        self.P = 0.5 * (self.P + self.P.T)

    def add_fix(self, t: float, position: np.ndarray, R: np.ndarray) -> None:
        """A GNSS fix (world ENU, m) with covariance ``R`` stamped ``t``."""
        z = np.asarray(position, dtype=float)
        if self.x is None:
            self.x = np.concatenate([z, np.zeros(3)])
            self.P = np.zeros((6, 6))
            self.P[:3, :3] = R
            self.P[3:, 3:] = self.init_speed_std**2 * np.eye(3)
            self.t = t
            return
        if t > self.t:
            self._predict(t)
        else:  # late: compare with the state moved back along the velocity
            z = z + (self.t - t) * self.x[3:]
        self._update(np.hstack([np.eye(3), np.zeros((3, 3))]), z, R)

    def add_velocity(self, t: float, velocity: np.ndarray, R: np.ndarray) -> None:
        """A velocity measurement (world ENU, m/s) with covariance ``R`` at ``t`` (ignored before the first fix)."""
        if self.x is None:
            return
        self._predict(t)
        self._update(np.hstack([np.zeros((3, 3)), np.eye(3)]), np.asarray(velocity, dtype=float), R)

    def state_at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(position, velocity, position covariance) at ``t`` (linear extrapolation either way)."""
        assert self.x is not None
        dt = t - self.t
        pos = self.x[:3] + dt * self.x[3:]
        P = self.P[:3, :3] + (dt * dt) * self.P[3:, 3:] + dt * (self.P[:3, 3:] + self.P[3:, :3])
        if dt > 0:
            P = P + process_noise(dt, self.accel_std)[:3, :3]
        return pos, self.x[3:].copy(), P


class Perception:
    """Detections, navigation and radar -> tracks of targets in the world frame (see the module docstring).

    ``distance`` defaults to :class:`~perception.distance.classical.ClassicalDistance` with
    ``config.distance``; ``payload`` is optional (the belief stays 0.5 without it).
    """

    def __init__(self, config: PerceptionConfig | str | None = None, distance: DistanceEstimator | None = None,
                 payload: PayloadClassifier | None = None):
        if isinstance(config, str):
            config = PerceptionConfig.preset(config, field="perception")
        elif config is None:
            config = PerceptionConfig()
        elif not isinstance(config, PerceptionConfig):
            raise ValueError(f"config: {config!r} is not allowed; expected a PerceptionConfig or a preset name "
                             f"{sorted(PerceptionConfig.PRESETS)}")
        if distance is not None and not isinstance(distance, DistanceEstimator):
            raise ValueError(f"distance: {distance!r} is not allowed; expected an object with "
                             "estimate(det, crop, intr) -> (range_m, sigma_m)")
        if payload is not None and not isinstance(payload, PayloadClassifier):
            raise ValueError(f"payload: {payload!r} is not allowed; expected an object with prob_loaded(crop)")
        self.config = config
        self.distance: DistanceEstimator = distance if distance is not None else ClassicalDistance(config.distance)
        self.payload = payload
        self.reset()

    def reset(self) -> None:
        """Forget every track, the own-position filter and the payload beliefs."""
        tcfg = self.config.tracker
        if self.config.accel_std is not None:
            tcfg = tcfg.replace(kalman=tcfg.kalman.replace(accel_std=self.config.accel_std))
        self.tracks = TrackManager(tcfg)
        self._info: dict[int, _TrackInfo] = {}
        self._own = OwnStateFilter(self.config.own_accel_std)
        self._best_id: int | None = None
        self._last_frame_t = -math.inf
        self._last_nav: NavSample | None = None

    # ---- own position ---------------------------------------------------------------------
    def add_fix(self, t: float, position: np.ndarray) -> None:
        """A GNSS fix of the observer's body position (world ENU, m) stamped ``t``, for the own filter."""
        if not self.config.own_filter:
            return
        z = np.asarray(position, dtype=float).reshape(-1)
        if z.shape != (3,) or not np.all(np.isfinite(z)) or not math.isfinite(t):
            raise ValueError(f"add_fix: ({t!r}, {position!r}) is not allowed; expected a finite time and 3 numbers")
        self._own.add_fix(float(t), z, self.config.navigation.position_cov)

    def add_velocity(self, t: float, velocity: np.ndarray, std: float | np.ndarray) -> None:
        """The observer's measured velocity (world ENU, m/s) with σ ``std`` (m/s, scalar or per axis)."""
        if not self.config.own_filter:
            return
        v = np.asarray(velocity, dtype=float).reshape(-1)
        sd = np.broadcast_to(np.asarray(std, dtype=float), (3,))
        if v.shape != (3,) or not np.all(np.isfinite(v)) or not math.isfinite(t) or np.any(~(sd >= 0)):
            raise ValueError(f"add_velocity: ({t!r}, {velocity!r}, {std!r}) is not allowed; expected a finite "
                             "time, 3 numbers and σ >= 0")
        self._own.add_velocity(float(t), v, np.diag(np.maximum(sd * sd, 1e-8)))

    def own_state(self, t: float, nav: NavSample | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """(position, velocity, position covariance) of the observer at ``t``: own filter, else ``nav``."""
        if self._own.initialized:
            return self._own.state_at(t)
        nav = nav if nav is not None else self._last_nav
        if nav is None:
            return None
        return nav.position.copy(), np.zeros(3), self.config.navigation.position_cov

    # ---- measurements ---------------------------------------------------------------------
    def _angle_cov(self, det: Detection, intr: Intrinsics) -> tuple[float, float]:
        c = self.config
        su = math.hypot(c.center_rel_std * det.width, c.center_abs_std_px)
        sv = math.hypot(c.center_rel_std * det.height, c.center_abs_std_px)
        u, v = det.center
        x, y = (u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy
        # exact pinhole derivatives: d(az)/du = 1/(fx(1+x²)), d(el)/dv = sqrt(1+x²)/(fy(1+x²+y²))
        d_az = 1.0 / (intr.fx * (1.0 + x * x))
        d_el = math.sqrt(1.0 + x * x) / (intr.fy * (1.0 + x * x + y * y))
        return (su * d_az) ** 2, (sv * d_el) ** 2

    def camera_pose(self, nav: NavSample, mount: Mount) -> Pose:
        """The camera's world pose as the observer believes it: own-position estimate, measured attitude, mount."""
        own = self.own_state(nav.t, nav)
        assert own is not None
        return mount.camera_pose(Pose.from_euler(own[0], nav.roll, nav.pitch, nav.yaw))

    def convert(self, det: Detection, nav: NavSample, intr: Intrinsics, mount: Mount,
                crop: np.ndarray | None = None, cam: Pose | None = None) -> CameraObservation | None:
        """One detection -> :class:`CameraObservation` (None when its range is unusable); ``cam`` is
        :meth:`camera_pose` when the caller has it already."""
        c = self.config
        rng_m, sig_m = self.distance.estimate(det, crop, intr)
        if not (math.isfinite(rng_m) and rng_m > 0 and math.isfinite(sig_m) and sig_m > 0):
            return None
        if rng_m > c.max_range_m:
            return None
        u, v = det.center
        fn = pixel_to_angles if c.angle_model == "exact" else approx_pixel_to_angles
        az, el = fn(float(u), float(v), intr)
        var_az, var_el = self._angle_cov(det, intr)
        rae = np.array([rng_m, az, el])
        cov = np.diag([sig_m * sig_m, var_az, var_el])
        own = self.own_state(det.t, nav)
        assert own is not None
        if cam is None:
            cam = mount.camera_pose(Pose.from_euler(own[0], nav.roll, nav.pitch, nav.yaw))
        kwargs = {"method": c.conversion, "attitude": (nav.roll, nav.pitch, nav.yaw),
                  "attitude_cov": c.navigation.attitude_var,
                  "position_cov": own[2] if c.own_position_error == "camera" else None}
        ref = self._predicted_direction(det.t, cam, az, el)
        scale = 1.0
        if ref is not None:
            info = self._info.get(ref[2].id)
            if c.range_calibration and info is not None and info.scale_n >= c.calibration_min_samples:
                scale = math.exp(info.log_scale)  # the shared range bias is calibrated away
                bias = float(getattr(self.distance, "bias_rel_std", 0.0))
                rel = math.sqrt(max((sig_m / rng_m) ** 2 - bias * bias, 0.0) + c.calibrated_range_rel_std**2)
                rng_m *= scale
                sig_m = rng_m * rel
            elif ref[2].updates_by_source.get("radar", 0) >= c.cue_min_updates:
                sig_m *= c.radar_range_priority  # an uncalibrated shared bias must not out-vote the radar range
            rae = np.array([rng_m, az, el])
            cov = np.diag([sig_m * sig_m, var_az, var_el])
        m = camera_measurement(det.t, rae, cov, cam, truth_id=det.truth_id, **kwargs)
        if ref is not None and c.orient_by_prediction:  # covariance along the track's line of sight
            R = camera_measurement(det.t, np.array([rng_m, ref[0], ref[1]]), cov, cam, **kwargs).R
            m = PositionMeasurement(m.t, m.z, R, "camera", m.truth_id)
        direction = (m.z - cam.position) / float(np.linalg.norm(m.z - cam.position))
        return CameraObservation(det, rae, cov, m, None, scale, cam.position.copy(), direction)

    def _predicted_direction(self, t: float, cam: Pose, az: float, el: float
                             ) -> tuple[float, float, Track] | None:
        """Camera (azimuth, elevation) of the track predicted closest in angle to (az, el) within the gate,
        and that track."""
        best, best_ang = None, math.radians(self.config.orient_gate_deg)
        u = np.array([math.cos(el) * math.sin(az), -math.sin(el), math.cos(el) * math.cos(az)])
        for tr in self.tracks.tracks:
            p = cam.apply_inverse(tr.state_at(t)[0][:3])
            n = float(np.linalg.norm(p))
            if n < 1e-6 or p[2] <= 0:
                continue
            ang = math.acos(max(-1.0, min(1.0, float(u @ p) / n)))
            if ang < best_ang:
                best_ang = ang
                best = (math.atan2(p[0], p[2]), math.atan2(-p[1], math.hypot(p[0], p[2])), tr)
        return best

    def _camera_coverage(self, cam: Pose, intr: Intrinsics) -> Callable[[np.ndarray], bool]:
        c = self.config
        width = getattr(getattr(self.distance, "config", None), "real_width_m", 0.5)

        def covered(p: np.ndarray) -> bool:
            x, y, z = cam.apply_inverse(p).tolist()
            if z <= 0.1 or math.sqrt(x * x + y * y + z * z) > c.max_range_m:
                return False
            u, v = intr.cx + intr.fx * x / z, intr.cy + intr.fy * y / z
            return intr.contains(u, v) and width * intr.fx / z >= c.coverage_min_width_px

        return covered

    # ---- the scans -----------------------------------------------------------------------
    def update(self, t: float, detections: Sequence[Detection], nav: NavSample | None, intrinsics: Intrinsics,
               mount: Mount, radar: Sequence[PositionMeasurement] | None = None,
               crops: Sequence[np.ndarray | None] | None = None,
               radar_coverage: Callable[[np.ndarray], bool] | None = None) -> PerceptionResult:
        """One camera frame at ``t`` (and the radar detections that came with it); returns the trusted tracks."""
        if not isinstance(intrinsics, Intrinsics):
            raise ValueError(f"intrinsics: {intrinsics!r} is not allowed; expected an Intrinsics")
        if not isinstance(mount, Mount):
            raise ValueError(f"mount: {mount!r} is not allowed; expected a perception.geometry.Mount")
        if crops is not None and len(crops) != len(detections):
            raise ValueError(f"crops: {len(crops)} crops is not allowed for {len(detections)} detections; "
                             "expected one (or None) per detection")
        radar_ms = list(radar or [])
        radar_t = max((m.t for m in radar_ms), default=-math.inf)
        if radar_ms and radar_t <= t:
            self.update_radar(radar_t, radar_ms, radar_coverage)
        result = PerceptionResult(t)
        if self.config.use_camera and nav is not None:
            if not isinstance(nav, NavSample):
                nav = NavSample.from_reading(nav, t)
            self._camera_scan(t, detections, nav, intrinsics, mount, crops, result)
        if radar_ms and radar_t > t:
            self.update_radar(radar_t, radar_ms, radar_coverage)
        result.tracks = self.trusted_tracks()
        result.best = self.best_track()
        return result

    def _camera_scan(self, t: float, detections: Sequence[Detection], nav: NavSample, intr: Intrinsics,
                     mount: Mount, crops: Sequence[np.ndarray | None] | None, result: PerceptionResult) -> None:
        self._last_nav = nav
        cam = self.camera_pose(nav, mount)
        obs: list[CameraObservation] = []
        crop_of: list[np.ndarray | None] = []
        for i, det in enumerate(detections):
            if not isinstance(det, Detection):
                raise ValueError(f"detections[{i}]: {type(det).__name__} is not allowed; expected a Detection")
            crop = crops[i] if crops is not None else None
            if det.confidence < self.config.min_confidence:
                result.rejected.append(det)
                continue
            o = self.convert(det, nav, intr, mount, crop, cam)
            if o is None:
                result.rejected.append(det)
                continue
            obs.append(o)
            crop_of.append(crop)
        before = {tr.id: tr.n_updates for tr in self.tracks.tracks}
        self.tracks.step(t, [o.measurement for o in obs], self._camera_coverage(cam, intr))
        self._last_frame_t = t
        by_meas = {id(o.measurement): k for k, o in enumerate(obs)}
        for tr in self.tracks.tracks:
            if tr.n_updates <= before.get(tr.id, 0) and tr.id in before:
                continue
            k = _taken(tr, by_meas)
            if k is None:
                continue
            o = obs[k] = dataclasses.replace(obs[k], track_id=tr.id)
            info = self._info_of(tr)
            info.confidences.append(o.detection.confidence)
            info.last_camera, info.last_camera_t = o, t
            self._calibrate(tr, info, o, t)
            if self.payload is not None and crop_of[k] is not None:
                p = float(self.payload.prob_loaded(crop_of[k]))
                info.payload_logodds = self.config.payload_forgetting * info.payload_logodds + _logit(p)
                info.payload_n += 1
        self._forget_dead()
        result.observations = obs

    def _info_of(self, tr: Track) -> _TrackInfo:
        return self._info.setdefault(tr.id, _TrackInfo(deque(maxlen=self.config.confidence_window)))

    def _calibrate(self, tr: Track, info: _TrackInfo, o: CameraObservation, t: float) -> None:
        """Learn log(track range / estimator range) from frames whose track range the radar fixes."""
        c = self.config
        if not c.range_calibration or t - info.last_radar_t > c.calibration_radar_age_s or o.camera_position is None:
            return
        d = tr.position - o.camera_position
        dist = float(np.linalg.norm(d))
        if dist <= 0:
            return
        u = d / dist
        if math.sqrt(max(float(u @ tr.kf.P[:3, :3] @ u), 0.0)) > c.calibration_max_rel_std * dist:
            return
        raw = float(o.rae[0]) / o.range_scale
        info.scale_n += 1
        info.log_scale += (math.log(dist / raw) - info.log_scale) / min(info.scale_n, c.calibration_window)

    def update_radar(self, t: float, measurements: Sequence[PositionMeasurement],
                     in_coverage: Callable[[np.ndarray], bool] | None = None) -> list[Track]:
        """One radar scan at ``t`` (world-frame measurements); returns the trusted tracks."""
        if self.config.use_radar:
            ms = [m for m in measurements if isinstance(m, PositionMeasurement) and m.source == "radar"]
            if len(ms) != len(measurements):
                raise ValueError("measurements: expected PositionMeasurement objects with source 'radar'")
            if self.config.own_position_error == "radar" and ms:
                own = self.own_state(t)
                if own is not None:  # the radar's world position seen from the own-estimate frame
                    ms = [PositionMeasurement(m.t, m.z, m.R + own[2], "radar", m.truth_id) for m in ms]
            before = {tr.id: tr.updates_by_source.get("radar", 0) for tr in self.tracks.tracks}
            self.tracks.step(t, ms, in_coverage)
            for tr in self.tracks.tracks:
                if tr.updates_by_source.get("radar", 0) > before.get(tr.id, 0):
                    self._info_of(tr).last_radar_t = t
            self._forget_dead()
        return self.trusted_tracks()

    def _forget_dead(self) -> None:
        alive = {tr.id for tr in self.tracks.tracks}
        for tid in [k for k in self._info if k not in alive]:
            del self._info[tid]

    # ---- beliefs -------------------------------------------------------------------------
    def track_confidence(self, track: Track) -> float:
        """Mean detector confidence of the track's last ``confidence_window`` camera detections (nan: none)."""
        info = self._info.get(track.id)
        if info is None or not info.confidences:
            return math.nan
        return float(np.mean(info.confidences))

    def trusted(self, track: Track) -> bool:
        """Confirmed by the tracker and either radar-supported or detected with enough confidence."""
        if not track.confirmed:
            return False
        if track.updates_by_source.get("radar", 0) >= self.config.cue_min_updates:
            return True
        conf = self.track_confidence(track)
        return math.isfinite(conf) and conf >= self.config.confirm_confidence

    def trusted_tracks(self) -> list[Track]:
        """The confirmed tracks that pass the confidence test, oldest first."""
        return [tr for tr in self.tracks.tracks if self.trusted(tr)]

    def best_track(self) -> Track | None:
        """The trusted track with the most updates, keeping the previous choice while it is trusted."""
        trusted = self.trusted_tracks()
        if not trusted:
            self._best_id = None
            return None
        for tr in trusted:
            if tr.id == self._best_id:
                return tr
        best = max(trusted, key=lambda tr: (tr.n_updates, -tr.id))
        self._best_id = best.id
        return best

    def radar_cue(self) -> Track | None:
        """A tentative track with at least ``cue_min_updates`` radar updates (the most), or None."""
        cands = [tr for tr in self.tracks.tracks if tr.updates_by_source.get("radar", 0) >= self.config.cue_min_updates]
        return max(cands, key=lambda tr: (tr.updates_by_source["radar"], -tr.id)) if cands else None

    def payload_prob(self, track: Track) -> float:
        """P(loaded) of a track from its fused classifier outputs (0.5 without any)."""
        info = self._info.get(track.id)
        if info is None or info.payload_n == 0:
            return 0.5
        return 1.0 / (1.0 + math.exp(-max(min(info.payload_logodds, 700.0), -700.0)))

    def estimate(self, t: float) -> TargetEstimate | None:
        """The best trusted track predicted to ``t``; without one, a radar cue; None when nothing is known."""
        track, confirmed = self.best_track(), True
        if track is None:
            track, confirmed = self.radar_cue(), False
            if track is None:
                return None
        x, P = track.state_at(t)
        n_cam, n_rad = track.updates_by_source.get("camera", 0), track.updates_by_source.get("radar", 0)
        source = "fused" if n_cam and n_rad else ("radar" if n_rad else "camera")
        info = self._info.get(track.id)
        in_view = info is not None and info.last_camera is not None and info.last_camera_t == self._last_frame_t
        det = info.last_camera.detection if in_view and info.last_camera is not None else None
        return TargetEstimate(t, track.id, x[:3].copy(), x[3:].copy(), P, source, confirmed, in_view, det,
                              self.payload_prob(track), info.last_camera if info is not None else None)


def _taken(track: Track, by_meas: dict[int, int]) -> int | None:
    """Index (in this scan) of the measurement ``track`` took, from its filter's measurement history."""
    hist = getattr(track.kf, "_hist", ())
    for m, _ in reversed(hist[-(len(by_meas) + 1):]):
        k = by_meas.get(id(m))
        if k is not None:
            return k
    return None
