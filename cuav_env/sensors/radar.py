"""Data-level radar (SPEC §5): detections with time stamps and covariance, no signal processing.

Parameter names follow MATLAB's ``radarDataGenerator`` where they apply, in snake_case:
``update_rate`` (UpdateRate, Hz), ``field_of_view_deg`` (FieldOfView, [azimuth, elevation]
extent), ``range_limits`` (RangeLimits, m), ``detection_probability`` (DetectionProbability at
``reference_range`` (ReferenceRange) for ``reference_rcs`` (ReferenceRCS, here m² not dBsm)),
``false_alarm_rate`` (FalseAlarmRate, per resolution cell), ``azimuth_resolution_deg``,
``elevation_resolution_deg``, ``range_resolution`` (AzimuthResolution, ElevationResolution,
RangeResolution), ``has_elevation`` (HasElevation), ``has_false_alarms`` (HasFalseAlarms),
``mounting_location`` (MountingLocation, world ENU m). The boresight is given as an azimuth
(from east towards north) and an elevation in the world frame instead of MountingAngles.

Radar frame: x along the boresight, y to its left, z up (boresight rotation Rz(az)·Ry(-el)).
Reported azimuth/elevation are in that frame (0, 0 = boresight); the SPEC §4 spherical vector
is (rho, theta = pi/2 - elevation, phi = azimuth).

Detection probability (``detection_model``):

* ``constant``: every target inside the coverage is detected with ``detection_probability``.
* ``swerling1`` (default): SNR = SNR_ref·(rcs/rcs_ref)·(R_ref/R)⁴ (the radar equation), and a
  Swerling-1 target with square-law detection has Pd = Pfa^(1/(1 + SNR)); SNR_ref follows from
  Pd = ``detection_probability`` at R_ref and rcs_ref: SNR_ref = ln(Pfa)/ln(Pd_ref) − 1.

False alarms: Poisson with mean Pfa × number of resolution cells in the coverage
(range span / range_resolution × az extent / az res × el extent / el res), placed uniformly in
(range, azimuth, elevation) over the coverage, like MATLAB's generator. Measurement noise is
Gaussian with fixed σ (``range_noise_std``, ``azimuth_noise_std_deg``,
``elevation_noise_std_deg``); without elevation measurement the reported elevation is the
boresight's with the σ of a uniform spread over the elevation extent. Targets are detected
independently (no merging within a resolution cell).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from perception.geometry import Pose, euler_to_matrix, spherical_to_cartesian_cov
from perception.tracking.measurements import PositionMeasurement, radar_measurement
from perception.validation import Config, ConfigError, option

Target = tuple[int, np.ndarray, float]
"""(truth_id, position_world (3,), rcs_m2) of one target."""


@dataclass(frozen=True)
class RadarConfig(Config):
    """A data-level radar; see the module docstring for the models and MATLAB's names."""

    # 150 m west of the scenarios' start area, looking east over it: the targets of every preset start
    # inside its beam (at the origin, under the observer, the beam passed below them)
    mounting_location: tuple[float, float, float] = option(
        (-150.0, 0.0, 2.0), doc="radar position, world ENU (m)"
    )
    boresight_azimuth_deg: float = option(0.0, ge=-180, le=360, doc="boresight azimuth from east to north")
    boresight_elevation_deg: float = option(10.0, ge=-90, le=90, doc="boresight elevation above horizontal")
    update_rate: float = option(5.0, gt=0, doc="scans per second (Hz)")
    field_of_view_deg: tuple[float, float] = option(
        (120.0, 40.0), gt=0, le=360, length=2, doc="[azimuth, elevation] coverage extent (deg)"
    )
    range_limits: tuple[float, float] = option((5.0, 2000.0), ge=0, length=2, doc="[min, max] range (m)")
    detection_model: str = option("swerling1", choices=("constant", "swerling1"), doc="Pd model")
    detection_probability: float = option(0.9, gt=0, le=1, doc="Pd (at the reference for swerling1)")
    reference_range: float = option(1000.0, gt=0, doc="range where Pd = detection_probability (m)")
    reference_rcs: float = option(0.1, gt=0, doc="RCS where Pd = detection_probability (m²)")
    false_alarm_rate: float = option(1e-6, ge=0, lt=1, doc="false-alarm probability per resolution cell")
    has_false_alarms: bool = option(True, doc="generate false alarms")
    range_resolution: float = option(5.0, gt=0, doc="range cell (m)")
    azimuth_resolution_deg: float = option(2.0, gt=0, doc="azimuth cell (deg)")
    elevation_resolution_deg: float = option(5.0, gt=0, doc="elevation cell (deg)")
    range_noise_std: float = option(2.0, ge=0, doc="σ of the range measurement (m)")
    azimuth_noise_std_deg: float = option(0.5, ge=0, doc="σ of the azimuth measurement (deg)")
    elevation_noise_std_deg: float = option(1.0, ge=0, doc="σ of the elevation measurement (deg)")
    has_elevation: bool = option(True, doc="whether elevation is measured")

    PRESETS = {
        "default": {},
        "perfect": {
            "detection_model": "constant",
            "detection_probability": 1.0,
            "has_false_alarms": False,
            "range_noise_std": 0.0,
            "azimuth_noise_std_deg": 0.0,
            "elevation_noise_std_deg": 0.0,
        },
    }

    def validate(self) -> None:
        lo, hi = self.range_limits
        if not lo < hi:
            raise ConfigError(
                "range_limits", f"{list(self.range_limits)!r} is not allowed; expected min < max"
            )
        if self.field_of_view_deg[1] > 180:
            raise ConfigError(
                "field_of_view_deg[1]", f"{self.field_of_view_deg[1]!r} is not allowed; expected <= 180"
            )
        if self.detection_model == "swerling1":
            if self.detection_probability >= 1.0:
                raise ConfigError(
                    "detection_probability",
                    "1.0 is not allowed with detection_model 'swerling1'; "
                    "expected < 1 (or use detection_model 'constant')",
                )
            if not self.false_alarm_rate > 0 or self.false_alarm_rate >= self.detection_probability:
                raise ConfigError(
                    "false_alarm_rate",
                    f"{self.false_alarm_rate!r} is not allowed with "
                    "'swerling1'; expected 0 < false_alarm_rate < detection_probability",
                )


@dataclass(frozen=True, eq=False)
class RadarDetection:
    """One radar detection at time ``t`` (s).

    ``range``, ``azimuth``, ``elevation`` (m, rad) are in the radar frame; ``covariance_spherical``
    is the covariance of the SPEC §4 vector (rho, theta, phi) in that order. ``position_world`` /
    ``covariance_world`` are the same detection in the world frame (Jacobian conversion).
    ``truth_id`` is the target's id, -1 for a false alarm (scoring only); ``snr`` is linear (nan
    for false alarms and for the constant model).
    """

    t: float
    range: float
    azimuth: float
    elevation: float
    covariance_spherical: np.ndarray
    position_world: np.ndarray
    covariance_world: np.ndarray
    radar_pose: Pose
    truth_id: int = -1
    snr: float = math.nan

    @property
    def spherical(self) -> np.ndarray:
        """(rho, theta, phi) per SPEC §4 (theta from the radar frame's zenith)."""
        return np.array([self.range, math.pi / 2 - self.elevation, self.azimuth])

    @property
    def is_false_alarm(self) -> bool:
        """Whether no target produced it (scoring only)."""
        return self.truth_id < 0

    def to_measurement(self, method: str = "jacobian") -> PositionMeasurement:
        """The tracker's world-frame measurement ('jacobian' or 'unscented' conversion)."""
        return radar_measurement(
            self.t,
            self.spherical,
            self.covariance_spherical,
            self.radar_pose,
            method=method,
            truth_id=self.truth_id,
        )


class Radar:
    """A radar producing :class:`RadarDetection` s at its own rate; all draws come from ``rng``."""

    def __init__(self, config: RadarConfig | None, rng: np.random.Generator):
        self.config = config or RadarConfig()
        if not isinstance(rng, np.random.Generator):
            raise ValueError(f"rng: {rng!r} is not allowed; expected a numpy.random.Generator")
        self.rng = rng
        c = self.config
        rot = euler_to_matrix(
            0.0, -math.radians(c.boresight_elevation_deg), math.radians(c.boresight_azimuth_deg)
        )
        self.pose = Pose(np.asarray(c.mounting_location, dtype=float), rot)
        self._half_az = math.radians(c.field_of_view_deg[0]) / 2
        self._half_el = math.radians(c.field_of_view_deg[1]) / 2
        self._sig = np.array(
            [
                c.range_noise_std,
                math.radians(c.azimuth_noise_std_deg),
                math.radians(c.elevation_noise_std_deg) if c.has_elevation else 0.0,
            ]
        )
        el_var = (
            math.radians(c.elevation_noise_std_deg) ** 2
            if c.has_elevation
            else (2 * self._half_el) ** 2 / 12.0
        )
        # (rho, theta, phi) covariance; a tiny floor keeps the perfect preset's covariances invertible
        self._cov_sph = np.diag(
            [
                max(c.range_noise_std**2, 1e-6),
                max(el_var, 1e-12),
                max(math.radians(c.azimuth_noise_std_deg) ** 2, 1e-12),
            ]
        )
        self._snr_ref = (
            math.log(c.false_alarm_rate) / math.log(c.detection_probability) - 1.0
            if c.detection_model == "swerling1"
            else math.nan
        )
        self._next_scan = 0

    def reset(self, rng: np.random.Generator | None = None) -> None:
        """Start a new episode: the first scan is due at t = 0."""
        if rng is not None:
            if not isinstance(rng, np.random.Generator):
                raise ValueError(f"rng: {rng!r} is not allowed; expected a numpy.random.Generator")
            self.rng = rng
        self._next_scan = 0

    @property
    def expected_false_alarms_per_scan(self) -> float:
        """Poisson mean of false alarms per scan (0 without false alarms)."""
        c = self.config
        if not c.has_false_alarms:
            return 0.0
        lo, hi = c.range_limits
        n_r = (hi - lo) / c.range_resolution
        n_az = c.field_of_view_deg[0] / c.azimuth_resolution_deg
        n_el = c.field_of_view_deg[1] / c.elevation_resolution_deg if c.has_elevation else 1.0
        return c.false_alarm_rate * n_r * n_az * max(n_el, 1.0)

    def due(self, t: float) -> bool:
        """Whether a scan is due at time ``t`` (scans at k / update_rate)."""
        return t >= self._next_scan / self.config.update_rate - 1e-9

    def detection_probability(self, rng_m: float, rcs: float) -> tuple[float, float]:
        """(Pd, SNR) for a target at range ``rng_m`` (m) with RCS ``rcs`` (m²) inside the coverage."""
        c = self.config
        if c.detection_model == "constant":
            return c.detection_probability, math.nan
        snr = self._snr_ref * (rcs / c.reference_rcs) * (c.reference_range / max(rng_m, 1e-3)) ** 4
        return c.false_alarm_rate ** (1.0 / (1.0 + snr)), snr

    def to_radar_frame(self, position_world: np.ndarray) -> tuple[float, float, float]:
        """(range, azimuth, elevation) of a world point in the radar frame (no noise)."""
        p = self.pose.apply_inverse(np.asarray(position_world, dtype=float))
        r = float(np.linalg.norm(p))
        return r, math.atan2(p[1], p[0]), math.atan2(p[2], math.hypot(p[0], p[1]))

    def in_coverage(self, position_world: np.ndarray) -> bool:
        """Whether a world point is inside the range limits and the field of view."""
        r, az, el = self.to_radar_frame(position_world)
        lo, hi = self.config.range_limits
        return lo <= r <= hi and abs(az) <= self._half_az and abs(el) <= self._half_el

    def _detection(
        self, t: float, r: float, az: float, el: float, truth_id: int, snr: float
    ) -> RadarDetection:
        r, az, el = float(r), float(az), float(el)
        sph = np.array([r, math.pi / 2 - el, az])
        p_radar, cov_radar = spherical_to_cartesian_cov(sph, self._cov_sph)
        R = self.pose.rotation
        return RadarDetection(
            t,
            r,
            az,
            el,
            self._cov_sph.copy(),
            self.pose.apply(p_radar),
            R @ cov_radar @ R.T,
            self.pose,
            truth_id,
            snr,
        )

    def scan(self, t: float, targets: Sequence[Target]) -> list[RadarDetection]:
        """One scan at ``t``: detections of ``targets`` (truth_id, position_world, rcs_m2) and false alarms.

        Detections come in random order. Calling it advances the schedule used by :meth:`due`.
        """
        c = self.config
        rng = self.rng
        self._next_scan = math.floor(t * c.update_rate + 1e-9) + 1
        lo, hi = c.range_limits
        out: list[RadarDetection] = []
        for k, tgt in enumerate(targets):
            try:
                truth_id, pos, rcs = tgt
            except (TypeError, ValueError):
                raise ValueError(
                    f"targets[{k}]: {tgt!r} is not allowed; expected (truth_id, position_world, rcs_m2)"
                ) from None
            if not rcs > 0:
                raise ValueError(f"targets[{k}].rcs_m2: {rcs!r} is not allowed; expected > 0")
            r, az, el = self.to_radar_frame(pos)
            if not (lo <= r <= hi and abs(az) <= self._half_az and abs(el) <= self._half_el):
                continue
            pd, snr = self.detection_probability(r, float(rcs))
            if rng.random() >= pd:
                continue
            n = rng.standard_normal(3) * self._sig
            el_m = el + n[2] if c.has_elevation else 0.0
            out.append(self._detection(t, max(r + n[0], 0.0), az + n[1], el_m, int(truth_id), snr))
        n_fa = rng.poisson(self.expected_false_alarms_per_scan) if c.has_false_alarms else 0
        for _ in range(n_fa):
            r = rng.uniform(lo, hi)
            az = rng.uniform(-self._half_az, self._half_az)
            el = rng.uniform(-self._half_el, self._half_el) if c.has_elevation else 0.0
            out.append(self._detection(t, r, az, el, -1, math.nan))
        if len(out) > 1:
            out = [out[i] for i in rng.permutation(len(out))]
        return out
