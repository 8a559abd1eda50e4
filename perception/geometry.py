"""Frames, rotations and coordinate conversions with covariance (see docs/conventions.md).

* Rotations: Euler roll/pitch/yaw (R = Rz(yaw)·Ry(pitch)·Rx(roll), ZYX intrinsic) <-> rotation
  matrix <-> quaternion (x, y, z, w). Functions broadcast over leading array dimensions; plain
  Python scalars take a fast ``math`` path (they are used every control step).
* Poses: :class:`Pose` (a frame's position and local-to-parent rotation) and :class:`Mount`
  (a camera on a gimbal at an offset on the body, FLU).
* Radar spherical (SPEC §4): the vector ``(rho, theta, phi)`` with ``theta`` the polar angle
  from the zenith and ``phi`` the azimuth from +x towards +y; covariances are in that order.
* Camera spherical: ``(range, azimuth, elevation)`` in the OpenCV camera frame, azimuth =
  atan2(x, z), elevation = atan2(-y, hypot(x, z)); ``range`` is the Euclidean distance.
* Covariance propagation by the analytic Jacobian and by the unscented transform (filterpy's
  ``MerweScaledSigmaPoints``).
* Geodetic <-> local ENU/NED through pymap3d around a :class:`GeodeticOrigin`, and the flat-earth
  small-distance formula kept for comparison only.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pymap3d
import scipy.linalg
from filterpy.kalman import MerweScaledSigmaPoints
from filterpy.kalman import unscented_transform as _filterpy_ut

from perception.validation import Config, option

ArrayLike = np.ndarray | float

WGS84_A = 6378137.0
"""WGS-84 semi-major axis (m)."""
WGS84_E2 = 6.69437999014e-3
"""WGS-84 first eccentricity squared."""

# Camera optical frame (x right, y down, z forward) expressed in a FLU frame: columns are the
# camera axes. Maps camera-frame vectors into the (gimbal) FLU frame.
R_FLU_FROM_OPTICAL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
R_FLU_FROM_OPTICAL.setflags(write=False)


def _is_scalar(*xs: object) -> bool:
    return all(isinstance(x, int | float) for x in xs)


def _check_shape(name: str, a: np.ndarray, tail: tuple[int, ...]) -> None:
    if a.shape[a.ndim - len(tail) :] != tail or a.ndim < len(tail):
        want = ", ".join(map(str, tail))
        raise ValueError(f"{name}: shape {a.shape} is not allowed; expected (..., {want})")


# --------------------------------------------------------------------------------------------
# Rotations
# --------------------------------------------------------------------------------------------


def euler_to_matrix(roll: ArrayLike, pitch: ArrayLike, yaw: ArrayLike) -> np.ndarray:
    """Rotation matrix R = Rz(yaw)·Ry(pitch)·Rx(roll) (body-to-world for an attitude), shape (..., 3, 3)."""
    if _is_scalar(roll, pitch, yaw):
        cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
        cy, sy = math.cos(yaw), math.sin(yaw)
        return np.array(
            [
                [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                [-sp, cp * sr, cp * cr],
            ]
        )
    r, p, y = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (roll, pitch, yaw)))
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    out = np.empty(r.shape + (3, 3))
    out[..., 0, 0] = cy * cp
    out[..., 0, 1] = cy * sp * sr - sy * cr
    out[..., 0, 2] = cy * sp * cr + sy * sr
    out[..., 1, 0] = sy * cp
    out[..., 1, 1] = sy * sp * sr + cy * cr
    out[..., 1, 2] = sy * sp * cr - cy * sr
    out[..., 2, 0] = -sp
    out[..., 2, 1] = cp * sr
    out[..., 2, 2] = cp * cr
    return out


def matrix_to_euler(R: np.ndarray) -> tuple[ArrayLike, ArrayLike, ArrayLike]:
    """(roll, pitch, yaw) of a rotation matrix (..., 3, 3); pitch in [-pi/2, pi/2].

    At gimbal lock (|pitch| = pi/2) roll is set to 0 and yaw carries the whole rotation.
    """
    R = np.asarray(R, dtype=float)
    _check_shape("R", R, (3, 3))
    sp = np.clip(-R[..., 2, 0], -1.0, 1.0)
    pitch = np.arcsin(sp)
    lock = np.abs(sp) > 1.0 - 1e-12
    roll = np.where(lock, 0.0, np.arctan2(R[..., 2, 1], R[..., 2, 2]))
    yaw = np.where(lock, np.arctan2(-R[..., 0, 1], R[..., 1, 1]), np.arctan2(R[..., 1, 0], R[..., 0, 0]))
    if R.ndim == 2:
        return float(roll), float(pitch), float(yaw)
    return roll, pitch, yaw


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of a quaternion (x, y, z, w) (normalised first), shape (..., 3, 3)."""
    q = np.asarray(q, dtype=float)
    _check_shape("q", q, (4,))
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(n == 0):
        raise ValueError("q: the zero quaternion has no rotation; expected a non-zero (x, y, z, w)")
    x, y, z, w = np.moveaxis(q / n, -1, 0)
    out = np.empty(q.shape[:-1] + (3, 3))
    out[..., 0, 0] = 1 - 2 * (y * y + z * z)
    out[..., 0, 1] = 2 * (x * y - z * w)
    out[..., 0, 2] = 2 * (x * z + y * w)
    out[..., 1, 0] = 2 * (x * y + z * w)
    out[..., 1, 1] = 1 - 2 * (x * x + z * z)
    out[..., 1, 2] = 2 * (y * z - x * w)
    out[..., 2, 0] = 2 * (x * z - y * w)
    out[..., 2, 1] = 2 * (y * z + x * w)
    out[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return out


def matrix_to_quat(R: np.ndarray) -> np.ndarray:
    """Quaternion (x, y, z, w) with w >= 0 of a rotation matrix (..., 3, 3) (Shepperd's method)."""
    R = np.asarray(R, dtype=float)
    _check_shape("R", R, (3, 3))
    m = R.reshape(-1, 3, 3)
    r00, r11, r22 = m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]
    tr = r00 + r11 + r22
    k = np.argmax(np.stack([r00, r11, r22, tr], axis=1), axis=1)
    d21, d02, d10 = m[:, 2, 1] - m[:, 1, 2], m[:, 0, 2] - m[:, 2, 0], m[:, 1, 0] - m[:, 0, 1]
    s01, s02, s12 = m[:, 0, 1] + m[:, 1, 0], m[:, 0, 2] + m[:, 2, 0], m[:, 1, 2] + m[:, 2, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        s = 2.0 * np.sqrt(
            np.clip(
                np.stack([1 + r00 - r11 - r22, 1 + r11 - r00 - r22, 1 + r22 - r00 - r11, 1 + tr], axis=1),
                0.0,
                None,
            )
        )
        cands = np.stack(
            [
                np.stack([0.25 * s[:, 0], s01 / s[:, 0], s02 / s[:, 0], d21 / s[:, 0]], axis=1),
                np.stack([s01 / s[:, 1], 0.25 * s[:, 1], s12 / s[:, 1], d02 / s[:, 1]], axis=1),
                np.stack([s02 / s[:, 2], s12 / s[:, 2], 0.25 * s[:, 2], d10 / s[:, 2]], axis=1),
                np.stack([d21 / s[:, 3], d02 / s[:, 3], d10 / s[:, 3], 0.25 * s[:, 3]], axis=1),
            ],
            axis=1,
        )
    q = cands[np.arange(m.shape[0]), k]
    q *= np.where(q[:, 3:4] < 0, -1.0, 1.0)
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return q.reshape(R.shape[:-2] + (4,))


def euler_to_quat(roll: ArrayLike, pitch: ArrayLike, yaw: ArrayLike) -> np.ndarray:
    """Quaternion (x, y, z, w) of R = Rz(yaw)·Ry(pitch)·Rx(roll), shape (..., 4)."""
    if _is_scalar(roll, pitch, yaw):
        cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
        cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
        cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
        return np.array(
            [
                sr * cp * cy - cr * sp * sy,
                cr * sp * cy + sr * cp * sy,
                cr * cp * sy - sr * sp * cy,
                cr * cp * cy + sr * sp * sy,
            ]
        )
    r, p, y = np.broadcast_arrays(*(0.5 * np.asarray(a, dtype=float) for a in (roll, pitch, yaw)))
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.stack(
        [
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
            cr * cp * cy + sr * sp * sy,
        ],
        axis=-1,
    )


def quat_to_euler(q: np.ndarray) -> tuple[ArrayLike, ArrayLike, ArrayLike]:
    """(roll, pitch, yaw) of a quaternion (x, y, z, w) (floats for a single quaternion)."""
    q = np.asarray(q, dtype=float)
    _check_shape("q", q, (4,))
    if q.ndim == 1:
        n = math.sqrt(float(q @ q))
        if n == 0:
            raise ValueError("q: the zero quaternion has no rotation; expected a non-zero (x, y, z, w)")
        x, y, z, w = (float(v) / n for v in q)
        sp = max(-1.0, min(1.0, 2.0 * (w * y - z * x)))
        if abs(sp) > 1.0 - 1e-12:  # gimbal lock: same convention as matrix_to_euler
            return matrix_to_euler(quat_to_matrix(q))
        return (
            math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y)),
            math.asin(sp),
            math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)),
        )
    return matrix_to_euler(quat_to_matrix(q))


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a ⊗ b of (x, y, z, w) quaternions (rotation b first, then a)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    ax, ay, az, aw = np.moveaxis(a, -1, 0)
    bx, by, bz, bw = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ],
        axis=-1,
    )


def quat_conjugate(q: np.ndarray) -> np.ndarray:
    """Conjugate (inverse for unit quaternions) of (x, y, z, w)."""
    q = np.array(q, dtype=float)
    q[..., :3] *= -1.0
    return q


def slerp(q0: np.ndarray, q1: np.ndarray, s: float) -> np.ndarray:
    """Spherical linear interpolation between unit quaternions; s = 0 gives q0, s = 1 gives q1."""
    q0 = np.asarray(q0, dtype=float) / np.linalg.norm(q0)
    q1 = np.asarray(q1, dtype=float) / np.linalg.norm(q1)
    d = float(q0 @ q1)
    if d < 0.0:
        q1, d = -q1, -d
    if d > 1.0 - 1e-9:
        q = q0 + s * (q1 - q0)
        return q / np.linalg.norm(q)
    ang = math.acos(d)
    return (math.sin((1 - s) * ang) * q0 + math.sin(s * ang) * q1) / math.sin(ang)


def euler_rate_matrix_world(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """E such that a small change d(roll, pitch, yaw) rotates the body by the world-frame vector E·d.

    Used to turn a roll/pitch/yaw covariance Σ into a world rotation-vector covariance E Σ Eᵀ.
    """
    del roll
    cy, sy, cp, sp = math.cos(yaw), math.sin(yaw), math.cos(pitch), math.sin(pitch)
    return np.array([[cy * cp, -sy, 0.0], [sy * cp, cy, 0.0], [-sp, 0.0, 1.0]])


def skew(v: np.ndarray) -> np.ndarray:
    """The cross-product matrix [v]x, so that skew(v) @ w == np.cross(v, w)."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def wrap_angle(a: ArrayLike) -> ArrayLike:
    """Angle(s) wrapped into [-pi, pi)."""
    if isinstance(a, int | float):
        return (a + math.pi) % (2 * math.pi) - math.pi
    return (np.asarray(a, dtype=float) + np.pi) % (2 * np.pi) - np.pi


# --------------------------------------------------------------------------------------------
# Poses and the camera mount
# --------------------------------------------------------------------------------------------


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class Pose:
    """A frame in its parent frame: ``p_parent = position + rotation @ p_local``."""

    position: np.ndarray
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))

    def __post_init__(self) -> None:
        p, r = np.asarray(self.position, dtype=float), np.asarray(self.rotation, dtype=float)
        if p.shape != (3,):
            raise ValueError(f"Pose.position: shape {p.shape} is not allowed; expected (3,)")
        if r.shape != (3, 3) or not np.allclose(r @ r.T, np.eye(3), atol=1e-6):
            raise ValueError(f"Pose.rotation: {r.tolist()} is not allowed; expected a 3x3 rotation matrix")
        object.__setattr__(self, "position", _frozen(p))
        object.__setattr__(self, "rotation", _frozen(r))

    @classmethod
    def from_quaternion(cls, position: np.ndarray, quaternion: np.ndarray) -> Pose:
        """Pose from a position and an (x, y, z, w) quaternion (PyBullet's order)."""
        return cls(np.asarray(position, dtype=float), quat_to_matrix(quaternion))

    @classmethod
    def from_euler(cls, position: np.ndarray, roll: float, pitch: float, yaw: float) -> Pose:
        """Pose from a position and roll/pitch/yaw (rad, ZYX as in the conventions)."""
        return cls(np.asarray(position, dtype=float), euler_to_matrix(roll, pitch, yaw))

    @property
    def quaternion(self) -> np.ndarray:
        """Rotation as an (x, y, z, w) quaternion."""
        return matrix_to_quat(self.rotation)

    @property
    def euler(self) -> tuple[float, float, float]:
        """Rotation as (roll, pitch, yaw)."""
        return matrix_to_euler(self.rotation)  # type: ignore[return-value]

    def apply(self, points: np.ndarray) -> np.ndarray:
        """Local-frame point(s) (..., 3) to the parent frame."""
        return np.asarray(points, dtype=float) @ self.rotation.T + self.position

    def apply_inverse(self, points: np.ndarray) -> np.ndarray:
        """Parent-frame point(s) (..., 3) to the local frame."""
        return (np.asarray(points, dtype=float) - self.position) @ self.rotation

    def compose(self, child: Pose) -> Pose:
        """The pose of ``child`` (given in this frame) in this frame's parent."""
        return Pose(self.position + self.rotation @ child.position, self.rotation @ child.rotation)

    def inverse(self) -> Pose:
        """The parent frame expressed in this frame."""
        return Pose(-self.rotation.T @ self.position, self.rotation.T)


@dataclass(frozen=True)
class Mount:
    """A camera on a gimbal fixed to the body (FLU) at ``offset`` (m).

    With all angles zero the optical axis points along body +x (forward), image x to the body's
    right and image y down. The gimbal rotation is Rz(yaw)·Ry(pitch)·Rx(roll) in body axes, so
    positive ``pitch`` tilts the camera down, positive ``yaw`` turns it left, ``roll`` rotates
    the image about the optical axis. Angles in rad.
    """

    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    roll: float = 0.0
    pitch: float = 0.0
    yaw: float = 0.0

    def __post_init__(self) -> None:
        if len(self.offset) != 3 or not all(math.isfinite(float(v)) for v in self.offset):
            raise ValueError(f"Mount.offset: {self.offset!r} is not allowed; expected 3 finite numbers (m)")
        for name in ("roll", "pitch", "yaw"):
            if not math.isfinite(float(getattr(self, name))):
                raise ValueError(
                    f"Mount.{name}: {getattr(self, name)!r} is not allowed; expected a finite angle (rad)"
                )

    @classmethod
    def from_deg(
        cls,
        offset: tuple[float, float, float] = (0.0, 0.0, 0.0),
        roll_deg: float = 0.0,
        pitch_deg: float = 0.0,
        yaw_deg: float = 0.0,
    ) -> Mount:
        """Mount from gimbal angles in degrees (user-facing configs)."""
        return cls(
            tuple(float(v) for v in offset),
            math.radians(roll_deg),
            math.radians(pitch_deg),
            math.radians(yaw_deg),
        )

    @property
    def rotation_body_camera(self) -> np.ndarray:
        """Maps camera (optical) vectors into the body frame."""
        return euler_to_matrix(float(self.roll), float(self.pitch), float(self.yaw)) @ R_FLU_FROM_OPTICAL

    @property
    def camera_in_body(self) -> Pose:
        """The camera frame as a pose in the body frame."""
        return Pose(np.asarray(self.offset, dtype=float), self.rotation_body_camera)

    def camera_pose(self, body_pose: Pose) -> Pose:
        """The camera's pose in the world given the body's pose in the world."""
        return body_pose.compose(self.camera_in_body)


def camera_pose(body_position: np.ndarray, body_quaternion: np.ndarray, mount: Mount) -> Pose:
    """Camera pose in the world from the body position and (x, y, z, w) attitude quaternion."""
    return mount.camera_pose(Pose.from_quaternion(body_position, body_quaternion))


# --------------------------------------------------------------------------------------------
# Spherical <-> Cartesian (radar, SPEC §4) and camera (range, azimuth, elevation)
# --------------------------------------------------------------------------------------------


def spherical_to_cartesian(s: np.ndarray) -> np.ndarray:
    """(rho, theta, phi) (..., 3), theta from the zenith, to (x, y, z) = rho(sinθcosφ, sinθsinφ, cosθ)."""
    s = np.asarray(s, dtype=float)
    _check_shape("s", s, (3,))
    rho, th, ph = s[..., 0], s[..., 1], s[..., 2]
    st = np.sin(th)
    return np.stack([rho * st * np.cos(ph), rho * st * np.sin(ph), rho * np.cos(th)], axis=-1)


def cartesian_to_spherical(p: np.ndarray) -> np.ndarray:
    """(x, y, z) (..., 3) to (rho, theta, phi), theta in [0, pi] from the zenith, phi in (-pi, pi]."""
    p = np.asarray(p, dtype=float)
    _check_shape("p", p, (3,))
    x, y, z = p[..., 0], p[..., 1], p[..., 2]
    rho = np.sqrt(x * x + y * y + z * z)
    return np.stack([rho, np.arctan2(np.hypot(x, y), z), np.arctan2(y, x)], axis=-1)


def spherical_jacobian(s: np.ndarray) -> np.ndarray:
    """d(x, y, z)/d(rho, theta, phi) at ``s`` (3,), a 3x3 matrix."""
    rho, th, ph = (float(v) for v in s)
    st, ct, sp, cp = math.sin(th), math.cos(th), math.sin(ph), math.cos(ph)
    return np.array(
        [
            [st * cp, rho * ct * cp, -rho * st * sp],
            [st * sp, rho * ct * sp, rho * st * cp],
            [ct, -rho * st, 0.0],
        ]
    )


def camera_rae_to_xyz(rae: np.ndarray) -> np.ndarray:
    """Camera (range, azimuth, elevation) (..., 3) to camera-frame xyz (x right, y down, z forward)."""
    rae = np.asarray(rae, dtype=float)
    _check_shape("rae", rae, (3,))
    d, az, el = rae[..., 0], rae[..., 1], rae[..., 2]
    ce = np.cos(el)
    return np.stack([d * ce * np.sin(az), -d * np.sin(el), d * ce * np.cos(az)], axis=-1)


def camera_xyz_to_rae(p: np.ndarray) -> np.ndarray:
    """Camera-frame xyz (..., 3) to (range, azimuth, elevation) per the conventions."""
    p = np.asarray(p, dtype=float)
    _check_shape("p", p, (3,))
    x, y, z = p[..., 0], p[..., 1], p[..., 2]
    rng = np.sqrt(x * x + y * y + z * z)
    return np.stack([rng, np.arctan2(x, z), np.arctan2(-y, np.hypot(x, z))], axis=-1)


def camera_rae_jacobian(rae: np.ndarray) -> np.ndarray:
    """d(x, y, z)/d(range, azimuth, elevation) in the camera frame at ``rae`` (3,)."""
    d, az, el = (float(v) for v in rae)
    sa, ca, se, ce = math.sin(az), math.cos(az), math.sin(el), math.cos(el)
    return np.array(
        [[ce * sa, d * ce * ca, -d * se * sa], [-se, 0.0, -d * ce], [ce * ca, -d * ce * sa, -d * se * ca]]
    )


def direction_to_azel(v: np.ndarray) -> tuple[ArrayLike, ArrayLike]:
    """World (ENU) azimuth atan2(y, x) (from east towards north) and elevation above the horizon."""
    v = np.asarray(v, dtype=float)
    _check_shape("v", v, (3,))
    az = np.arctan2(v[..., 1], v[..., 0])
    el = np.arctan2(v[..., 2], np.hypot(v[..., 0], v[..., 1]))
    if v.ndim == 1:
        return float(az), float(el)
    return az, el


def _check_cov(name: str, cov: np.ndarray, n: int) -> np.ndarray:
    cov = np.asarray(cov, dtype=float)
    if cov.shape != (n, n) or not np.all(np.isfinite(cov)):
        raise ValueError(f"{name}: shape {cov.shape} is not allowed; expected a finite ({n}, {n}) covariance")
    return cov


def jacobian_covariance(jacobian: np.ndarray, cov: np.ndarray) -> np.ndarray:
    """First-order propagated covariance J Σ Jᵀ."""
    J = np.asarray(jacobian, dtype=float)
    return J @ _check_cov("cov", cov, J.shape[1]) @ J.T


def spherical_to_cartesian_cov(s: np.ndarray, cov: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(xyz, Σ_cart) from (rho, theta, phi) and its covariance by the Jacobian (SPEC §4)."""
    s = np.asarray(s, dtype=float)
    return spherical_to_cartesian(s), jacobian_covariance(spherical_jacobian(s), cov)


def camera_rae_to_xyz_cov(rae: np.ndarray, cov: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(xyz_c, Σ) from camera (range, azimuth, elevation) and its covariance by the Jacobian."""
    rae = np.asarray(rae, dtype=float)
    return camera_rae_to_xyz(rae), jacobian_covariance(camera_rae_jacobian(rae), cov)


def _robust_sqrt(P: np.ndarray) -> np.ndarray:
    """U with UᵀU = P: Cholesky, or a symmetric eigen square root for semi-definite P."""
    try:
        return scipy.linalg.cholesky(P)
    except np.linalg.LinAlgError:
        w, V = np.linalg.eigh(0.5 * (P + P.T))
        return (V * np.sqrt(np.clip(w, 0.0, None))) @ V.T


def unscented_transform(
    fn: Callable[[np.ndarray], np.ndarray],
    mean: np.ndarray,
    cov: np.ndarray,
    *,
    alpha: float = 1.0,
    beta: float = 2.0,
    kappa: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Mean and covariance of ``fn(x)`` for x ~ N(mean, cov) by the scaled unscented transform.

    ``fn`` maps sigma points (2n+1, n) to outputs (2n+1, m). Sigma points come from filterpy's
    ``MerweScaledSigmaPoints``; the defaults (alpha 1, beta 2, kappa 3 - n) are Julier's choice
    for Gaussian inputs (for n = 3 the sigma points sit at ±sqrt(3)σ). Outputs that are angles
    must not wrap across ±pi between sigma points (true for the conversions here).
    """
    mean = np.asarray(mean, dtype=float).ravel()
    n = mean.size
    cov = _check_cov("cov", cov, n)
    pts = MerweScaledSigmaPoints(
        n, alpha=alpha, beta=beta, kappa=(3.0 - n) if kappa is None else kappa, sqrt_method=_robust_sqrt
    )
    sig = pts.sigma_points(mean, cov)
    out = np.asarray(fn(sig), dtype=float)
    m, c = _filterpy_ut(out, pts.Wm, pts.Wc)
    return m, 0.5 * (c + c.T)


def spherical_to_cartesian_ut(
    s: np.ndarray, cov: np.ndarray, **kwargs: float
) -> tuple[np.ndarray, np.ndarray]:
    """(mean xyz, Σ_cart) from (rho, theta, phi) and its covariance by the unscented transform."""
    return unscented_transform(spherical_to_cartesian, s, cov, **kwargs)


def camera_rae_to_xyz_ut(rae: np.ndarray, cov: np.ndarray, **kwargs: float) -> tuple[np.ndarray, np.ndarray]:
    """(mean xyz_c, Σ) from camera (range, azimuth, elevation) and covariance by the unscented transform."""
    return unscented_transform(camera_rae_to_xyz, rae, cov, **kwargs)


# --------------------------------------------------------------------------------------------
# Geodetic <-> local ENU / NED
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class GeodeticOrigin(Config):
    """The world frame's origin on the WGS-84 ellipsoid (default: PX4's SITL home, Zurich)."""

    lat_deg: float = option(47.397742, ge=-90.0, le=90.0, doc="latitude (deg)")
    lon_deg: float = option(8.545594, ge=-180.0, le=180.0, doc="longitude (deg)")
    alt_m: float = option(488.0, ge=-1000.0, le=100000.0, doc="ellipsoidal altitude (m)")


def geodetic_to_enu(
    lat_deg: ArrayLike, lon_deg: ArrayLike, alt_m: ArrayLike, origin: GeodeticOrigin
) -> np.ndarray:
    """WGS-84 lat/lon (deg)/altitude (m) to local ENU (..., 3) around ``origin`` (pymap3d, exact)."""
    e, n, u = pymap3d.geodetic2enu(lat_deg, lon_deg, alt_m, origin.lat_deg, origin.lon_deg, origin.alt_m)
    return np.stack(np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (e, n, u))), axis=-1)


def enu_to_geodetic(enu: np.ndarray, origin: GeodeticOrigin) -> tuple[ArrayLike, ArrayLike, ArrayLike]:
    """Local ENU (..., 3) around ``origin`` to (lat_deg, lon_deg, alt_m) (pymap3d, exact)."""
    enu = np.asarray(enu, dtype=float)
    _check_shape("enu", enu, (3,))
    lat, lon, h = pymap3d.enu2geodetic(
        enu[..., 0], enu[..., 1], enu[..., 2], origin.lat_deg, origin.lon_deg, origin.alt_m
    )
    if enu.ndim == 1:
        return float(lat), float(lon), float(h)
    return np.asarray(lat), np.asarray(lon), np.asarray(h)


def enu_to_ned(enu: np.ndarray) -> np.ndarray:
    """ENU (..., 3) to NED (..., 3) (swap east/north, negate up)."""
    enu = np.asarray(enu, dtype=float)
    return np.stack([enu[..., 1], enu[..., 0], -enu[..., 2]], axis=-1)


ned_to_enu = enu_to_ned  # the map is its own inverse


def geodetic_to_ned(
    lat_deg: ArrayLike, lon_deg: ArrayLike, alt_m: ArrayLike, origin: GeodeticOrigin
) -> np.ndarray:
    """WGS-84 lat/lon/alt to local NED (..., 3) around ``origin``."""
    return enu_to_ned(geodetic_to_enu(lat_deg, lon_deg, alt_m, origin))


def ned_to_geodetic(ned: np.ndarray, origin: GeodeticOrigin) -> tuple[ArrayLike, ArrayLike, ArrayLike]:
    """Local NED (..., 3) around ``origin`` to (lat_deg, lon_deg, alt_m)."""
    return enu_to_geodetic(ned_to_enu(ned), origin)


def _flat_radii(origin: GeodeticOrigin, radius_m: float | None) -> tuple[float, float]:
    """(north metres per rad of latitude, east metres per rad of longitude) at the origin."""
    phi = math.radians(origin.lat_deg)
    if radius_m is None:
        s2 = math.sin(phi) ** 2
        rn = WGS84_A / math.sqrt(1.0 - WGS84_E2 * s2)  # prime vertical radius of curvature
        rm = rn * (1.0 - WGS84_E2) / (1.0 - WGS84_E2 * s2)  # meridian radius of curvature
        return rm + origin.alt_m, (rn + origin.alt_m) * math.cos(phi)
    if not radius_m > 0:
        raise ValueError(f"radius_m: {radius_m!r} is not allowed; expected > 0 or None")
    return radius_m, radius_m * math.cos(phi)


def flat_earth_geodetic_to_enu(
    lat_deg: ArrayLike,
    lon_deg: ArrayLike,
    alt_m: ArrayLike,
    origin: GeodeticOrigin,
    radius_m: float | None = None,
) -> np.ndarray:
    """Flat-earth small-distance approximation of :func:`geodetic_to_enu`, for comparison only.

    north = R_M·Δlat, east = R_N·cos(lat0)·Δlon, up = Δalt. With ``radius_m=None`` R_M and R_N
    are WGS-84's meridian and prime-vertical radii of curvature at the origin plus its altitude
    (MATLAB's ``lla2flat`` form); with a number, a spherical earth of that radius (the formula
    R·Δlat, R·cos(lat0)·Δlon used in the published work). It ignores the earth's curvature (the
    local-up error grows as d²/2R, ~8 cm at 1 km); use :func:`geodetic_to_enu` in the pipeline.
    """
    rm, re = _flat_radii(origin, radius_m)
    dlat = np.radians(np.asarray(lat_deg, dtype=float) - origin.lat_deg)
    dlon = wrap_angle(np.radians(np.asarray(lon_deg, dtype=float) - origin.lon_deg))
    return np.stack(
        np.broadcast_arrays(re * dlon, rm * dlat, np.asarray(alt_m, dtype=float) - origin.alt_m), axis=-1
    )


def flat_earth_enu_to_geodetic(
    enu: np.ndarray, origin: GeodeticOrigin, radius_m: float | None = None
) -> tuple[ArrayLike, ArrayLike, ArrayLike]:
    """Inverse of :func:`flat_earth_geodetic_to_enu` (comparison only)."""
    enu = np.asarray(enu, dtype=float)
    _check_shape("enu", enu, (3,))
    rm, re = _flat_radii(origin, radius_m)
    lat = origin.lat_deg + np.degrees(enu[..., 1] / rm)
    lon = origin.lon_deg + np.degrees(enu[..., 0] / re)
    alt = origin.alt_m + enu[..., 2]
    if enu.ndim == 1:
        return float(lat), float(lon), float(alt)
    return lat, lon, alt
