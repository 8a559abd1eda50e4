"""Rotations: Euler roll/pitch/yaw (R = Rz(yaw)·Ry(pitch)·Rx(roll), ZYX intrinsic) <-> rotation matrix
<-> quaternion (x, y, z, w), quaternion algebra and angle wrapping.

Functions broadcast over leading array dimensions; plain Python scalars take a fast ``math``
path (they are used every control step).
"""

from __future__ import annotations

import math

import numpy as np

from perception.geometry.arrays import ArrayLike, check_shape


def _is_scalar(*xs: object) -> bool:
    return all(isinstance(x, int | float) for x in xs)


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
    check_shape("R", R, (3, 3))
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
    check_shape("q", q, (4,))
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
    check_shape("R", R, (3, 3))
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
    check_shape("q", q, (4,))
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
