"""Poses: :class:`Pose` (a frame's position and local-to-parent rotation) and :class:`Mount` (a camera
on a gimbal at an offset on the body, FLU), and the camera optical frame in FLU."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from perception.geometry.rotations import euler_to_matrix, matrix_to_euler, matrix_to_quat, quat_to_matrix

# Camera optical frame (x right, y down, z forward) expressed in a FLU frame: columns are the
# camera axes. Maps camera-frame vectors into the (gimbal) FLU frame.
R_FLU_FROM_OPTICAL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
R_FLU_FROM_OPTICAL.setflags(write=False)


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
