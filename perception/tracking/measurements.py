"""Position measurements in the world frame, built from camera or radar observations.

Both sensors end up as a :class:`PositionMeasurement`: a world-frame (ENU) position ``z`` with
its 3x3 covariance ``R`` and the time stamp ``t`` the observation describes (not the time it
arrived). The tracker fuses them in one constant-velocity filter.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from perception.geometry import (
    Pose,
    camera_rae_jacobian,
    camera_rae_to_xyz,
    camera_rae_to_xyz_ut,
    euler_rate_matrix_world,
    skew,
    spherical_jacobian,
    spherical_to_cartesian,
    spherical_to_cartesian_ut,
)
from perception.validation import is_finite_number

SOURCES = ("camera", "radar", "ground_camera", "teammate")
"""Measurement sources: the observer's camera, the ground radar, the ground pan-tilt camera, and another
observer's camera (its world-frame measurements, sent over a datalink)."""
METHODS = ("jacobian", "unscented")


@dataclass(frozen=True, eq=False, slots=True)
class PositionMeasurement:
    """A world-frame position ``z`` (3,) with covariance ``R`` (3, 3) at time ``t`` (s).

    ``source`` is one of :data:`SOURCES`. ``truth_id`` is for scoring in simulation only (-1 for
    a false alarm); the tracker never reads it. ``origin`` (3,), when given, is where the sensor
    was (world frame): ``z`` then lies on a line of sight from it, and the filter also gates on
    the bearing (:mod:`perception.tracking.kalman`), which a monocular range σ comparable to the
    range itself would otherwise leave open along the whole line, behind the camera included.

    ``correlated`` (3,), when given, is a part of the error that the same sensor's earlier measurements of
    the target share: the error is ``w + ξ·correlated`` with ``w`` ~ N(0, ``R``) fresh each time and ξ a
    unit-variance score that changes slowly (a learned range's error for one target, which persists
    over frames). A filter with a correlation time models ξ (a Schmidt consider state); one without
    takes the error as white with the covariance :attr:`R_total` = R + correlated·correlatedᵀ.
    """

    t: float
    z: np.ndarray
    R: np.ndarray
    source: str = "camera"
    truth_id: int | None = None
    origin: np.ndarray | None = None
    correlated: np.ndarray | None = None
    _los: tuple[float, ...] | None = field(default=None, init=False, repr=False)
    _R_total: np.ndarray | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        if not is_finite_number(self.t):
            raise ValueError(f"PositionMeasurement.t: {self.t!r} is not allowed; expected a finite time (s)")
        z = np.asarray(self.z, dtype=float).reshape(-1)
        R = np.asarray(self.R, dtype=float)
        if z.shape != (3,) or not np.all(np.isfinite(z)):
            raise ValueError(
                f"PositionMeasurement.z: {self.z!r} is not allowed; expected 3 finite numbers (m)"
            )
        if R.shape != (3, 3) or not np.all(np.isfinite(R)):
            raise ValueError(
                f"PositionMeasurement.R: shape {R.shape} is not allowed; expected a finite (3, 3) matrix"
            )
        R = 0.5 * (R + R.T)
        if not _positive_definite(R):
            raise ValueError(
                f"PositionMeasurement.R: {R.tolist()} is not allowed; expected positive definite"
            )
        if self.source not in SOURCES:
            raise ValueError(
                f"PositionMeasurement.source: {self.source!r} is not allowed; choose one of {list(SOURCES)}"
            )
        if self.origin is not None:
            origin = np.asarray(self.origin, dtype=float).reshape(-1)
            if origin.shape != (3,) or not np.all(np.isfinite(origin)):
                raise ValueError(
                    f"PositionMeasurement.origin: {self.origin!r} is not allowed; expected 3 finite numbers (m) or None"
                )
            origin.setflags(write=False)
            object.__setattr__(self, "origin", origin)
        R_total = R
        if self.correlated is not None:
            corr = np.asarray(self.correlated, dtype=float).reshape(-1)
            if corr.shape != (3,) or not np.all(np.isfinite(corr)):
                raise ValueError(f"PositionMeasurement.correlated: {self.correlated!r} is not allowed; "
                                 "expected 3 finite numbers (m per unit score) or None")
            corr.setflags(write=False)
            object.__setattr__(self, "correlated", corr)
            R_total = R + np.outer(corr, corr)
            R_total.setflags(write=False)
        object.__setattr__(self, "_R_total", R_total)
        z.setflags(write=False)
        R.setflags(write=False)
        object.__setattr__(self, "t", float(self.t))
        object.__setattr__(self, "z", z)
        object.__setattr__(self, "R", R)

    @property
    def R_total(self) -> np.ndarray:
        """The whole error's covariance: ``R`` plus the correlated part's (``R`` itself without one)."""
        return self._R_total

    @property
    def line_of_sight(self) -> tuple[float, ...] | None:
        """With ``origin``: (origin, unit line of sight u, two unit vectors a, b across it, |z - origin|², and
        :attr:`R_total`'s across-line parts a·R·a, a·R·b, b·R·b), flat; None without an origin or with ``z``
        at it.
        Computed on first use (the filter's bearing gate, once the Cartesian gate has passed) and kept."""
        if self.origin is None:
            return None
        if self._los is None:
            object.__setattr__(self, "_los", _line_of_sight(self.origin, self.z, self.R_total) or ())
        return self._los or None


def _line_of_sight(origin: np.ndarray, z: np.ndarray, R: np.ndarray) -> tuple[float, ...] | None:
    """:attr:`PositionMeasurement.line_of_sight` (None when ``z`` is at the origin)."""
    ox, oy, oz = origin.tolist()
    zx, zy, zz = z.tolist()
    ux, uy, uz = zx - ox, zy - oy, zz - oz
    rho2 = ux * ux + uy * uy + uz * uz
    if rho2 < 1e-18:
        return None
    inv = 1.0 / math.sqrt(rho2)
    ux, uy, uz = ux * inv, uy * inv, uz * inv
    # a = u x (the x or the y axis), normalised; b = u x a
    ax, ay, az = (0.0, uz, -uy) if abs(ux) < 0.9 else (-uz, 0.0, ux)
    n = 1.0 / math.sqrt(ax * ax + ay * ay + az * az)
    ax, ay, az = ax * n, ay * n, az * n
    bx, by, bz = uy * az - uz * ay, uz * ax - ux * az, ux * ay - uy * ax
    (r00, r01, r02), (_, r11, r12), (_, _, r22) = R.tolist()
    ra = (r00 * ax + r01 * ay + r02 * az, r01 * ax + r11 * ay + r12 * az, r02 * ax + r12 * ay + r22 * az)
    raa = ax * ra[0] + ay * ra[1] + az * ra[2]
    rab = bx * ra[0] + by * ra[1] + bz * ra[2]
    rbb = (bx * (r00 * bx + r01 * by + r02 * bz) + by * (r01 * bx + r11 * by + r12 * bz)
           + bz * (r02 * bx + r12 * by + r22 * bz))
    return (ox, oy, oz, ux, uy, uz, ax, ay, az, bx, by, bz, rho2, raa, rab, rbb)


def _positive_definite(R: np.ndarray) -> bool:
    """Sylvester's criterion for a symmetric 3x3 matrix (cheap: used per measurement)."""
    a, b, c, d, e, f = R[0, 0], R[0, 1], R[0, 2], R[1, 1], R[1, 2], R[2, 2]
    m2 = a * d - b * b
    det = a * (d * f - e * e) - b * (b * f - e * c) + c * (b * e - d * c)
    return bool(a > 0 and m2 > 0 and det > 0)


def _cov3(name: str, cov: np.ndarray | None) -> np.ndarray | None:
    if cov is None:
        return None
    c = np.asarray(cov, dtype=float)
    if c.shape == (3,):
        c = np.diag(c)
    if c.shape != (3, 3) or not np.all(np.isfinite(c)):
        raise ValueError(f"{name}: shape {c.shape} is not allowed; expected (3, 3) or (3,) variances")
    return c


def _check_method(method: str) -> None:
    if method not in METHODS:
        raise ValueError(f"method: {method!r} is not allowed; choose one of {list(METHODS)}")


def camera_measurement(
    t: float,
    rae: np.ndarray,
    cov_rae: np.ndarray,
    camera_pose: Pose,
    *,
    method: str = "jacobian",
    attitude: tuple[float, float, float] | None = None,
    attitude_cov: np.ndarray | None = None,
    position_cov: np.ndarray | None = None,
    truth_id: int | None = None,
    min_variance: float = 1e-6,
    source: str = "camera",
    range_correlated_share: float = 0.0,
) -> PositionMeasurement:
    """A world-frame measurement from camera (range, azimuth, elevation) in the camera frame.

    ``cov_rae`` is the (range, azimuth, elevation) covariance (3x3, or 3 variances); take the
    range variance from the distance regressor's predicted uncertainty when it has one.
    ``camera_pose`` is the camera's pose in the world built from the *measured* navigation
    reading. Navigation errors can be folded into R: ``position_cov`` (GNSS, world ENU, m²) adds
    directly; ``attitude_cov`` (roll, pitch, yaw variances or 3x3, rad²) at ``attitude`` (the
    measured roll, pitch, yaw) adds [r]x E Σ Eᵀ [r]xᵀ with r the camera-to-target vector (the
    lever arm from the body centre to the camera is neglected: an error below offset·σ_att).
    ``method`` picks the Jacobian (SPEC §4) or the unscented transform for the conversion.
    ``source`` names the camera ('camera': the observer's; 'ground_camera': a fixed one).
    ``range_correlated_share`` (0..1) is the share of the range variance that persists over frames: it
    leaves ``R`` and becomes the measurement's ``correlated`` part, along the line of sight.
    """
    _check_method(method)
    if not (is_finite_number(range_correlated_share) and 0.0 <= range_correlated_share < 1.0):
        raise ValueError(f"range_correlated_share: {range_correlated_share!r} is not allowed; expected 0 <= share < 1")
    rae = np.asarray(rae, dtype=float)
    if rae.shape != (3,) or not np.all(np.isfinite(rae)) or rae[0] <= 0:
        raise ValueError(f"rae: {rae.tolist()} is not allowed; expected (range > 0, azimuth, elevation)")
    cov = _cov3("cov_rae", cov_rae)
    correlated_c = None
    if range_correlated_share > 0.0:
        cov = cov.copy()
        range_var = float(cov[0, 0])
        cov[0, 0] = (1.0 - range_correlated_share) * range_var
        correlated_c = math.sqrt(range_correlated_share * range_var)
    if method == "jacobian":
        xyz = camera_rae_to_xyz(rae)
        J = camera_rae_jacobian(rae)
        cov_c = J @ cov @ J.T
    else:
        xyz, cov_c = camera_rae_to_xyz_ut(rae, cov)
    Rwc = camera_pose.rotation
    r_world = Rwc @ xyz
    R = Rwc @ cov_c @ Rwc.T
    att = _cov3("attitude_cov", attitude_cov)
    if att is not None:
        if attitude is None:
            raise ValueError(
                "attitude: None is not allowed when attitude_cov is given; pass (roll, pitch, yaw)"
            )
        E = euler_rate_matrix_world(*attitude)
        A = skew(r_world) @ E
        R = R + A @ att @ A.T
    pos = _cov3("position_cov", position_cov)
    if pos is not None:
        R = R + pos
    R = R + min_variance * np.eye(3)
    correlated = None if correlated_c is None else r_world * (correlated_c / float(np.linalg.norm(r_world)))
    return PositionMeasurement(t, camera_pose.position + r_world, R, source, truth_id,
                               origin=camera_pose.position, correlated=correlated)


def radar_measurement(
    t: float,
    spherical: np.ndarray,
    cov_spherical: np.ndarray,
    radar_pose: Pose,
    *,
    method: str = "jacobian",
    truth_id: int | None = None,
    min_variance: float = 1e-6,
) -> PositionMeasurement:
    """A world-frame measurement from a radar detection (rho, theta, phi) in the radar's frame.

    ``spherical`` follows SPEC §4 (theta from the radar frame's zenith, phi from its +x towards
    +y) with covariance ``cov_spherical`` in the same order. ``radar_pose`` maps the radar frame
    to the world.
    """
    _check_method(method)
    s = np.asarray(spherical, dtype=float)
    if s.shape != (3,) or not np.all(np.isfinite(s)) or s[0] < 0:
        raise ValueError(f"spherical: {s.tolist()} is not allowed; expected (rho >= 0, theta, phi)")
    cov = _cov3("cov_spherical", cov_spherical)
    if method == "jacobian":
        xyz = spherical_to_cartesian(s)
        J = spherical_jacobian(s)
        cov_r = J @ cov @ J.T
    else:
        xyz, cov_r = spherical_to_cartesian_ut(s, cov)
    Rw = radar_pose.rotation
    R = Rw @ cov_r @ Rw.T + min_variance * np.eye(3)
    return PositionMeasurement(t, radar_pose.position + Rw @ xyz, R, "radar", truth_id)
