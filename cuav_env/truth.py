"""Ground truth of one step: where the target really is, as the observer's camera sees it."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from contextlib import AbstractContextManager
from dataclasses import dataclass

import numpy as np
import pybullet as p

from cuav_env.drones.drone import Drone, DroneState
from cuav_env.sensors.camera import Box, Camera, CameraPose

HideFn = Callable[[Sequence[int]], AbstractContextManager[None]]


@dataclass(frozen=True, slots=True)
class Truth:
    """Truth about one target relative to the observer at one instant."""

    t: float
    observer: DroneState
    target: DroneState
    camera_position: np.ndarray
    distance: float  # m, camera to target centre
    azimuth: float  # rad, camera frame (conventions.md)
    elevation: float  # rad, camera frame
    box: Box | None  # full-resolution pixels; None when out of the image
    truncated: bool
    rel_pos_heading: tuple[float, float, float]  # target - observer, heading frame (m)
    rel_vel_heading: tuple[float, float, float]  # target velocity - observer velocity (m/s)
    observer_yaw: float
    visible_pixels: int | None = None  # from the segmentation mask (None: box is only projected)
    visible_fraction: float = 1.0  # visible pixels / pixels without occluders
    occluded: bool = False
    exact: bool = False  # box measured on the rendered mask, not projected from the geometry

    @property
    def in_view(self) -> bool:
        return self.box is not None

    def as_info(self, model: str, payload: str) -> dict:
        """Plain-data form for ``info["truth"]`` (degrees for angles, lists for vectors)."""
        return {
            "t": self.t,
            "observer_position": list(self.observer.position),
            "observer_velocity": list(self.observer.velocity),
            "observer_rpy_deg": [math.degrees(a) for a in p.getEulerFromQuaternion(self.observer.quaternion)],
            "target_position": list(self.target.position),
            "target_velocity": list(self.target.velocity),
            "camera_position": self.camera_position.tolist(),
            "distance": self.distance,
            "azimuth_deg": math.degrees(self.azimuth),
            "elevation_deg": math.degrees(self.elevation),
            "box": list(self.box) if self.box is not None else None,
            "in_view": self.in_view,
            "truncated": self.truncated,
            "occluded": self.occluded,
            "visible_pixels": self.visible_pixels,
            "visible_fraction": self.visible_fraction,
            "box_source": "mask" if self.exact else "projected",
            "payload": payload,
            "loaded": payload != "none",
            "model": model,
        }


def _rotation(q: tuple[float, float, float, float]) -> np.ndarray:
    qx, qy, qz, qw = q
    return np.array(((1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qz * qw), 2 * (qx * qz + qy * qw)),
                     (2 * (qx * qy + qz * qw), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qx * qw)),
                     (2 * (qx * qz - qy * qw), 2 * (qy * qz + qx * qw), 1 - 2 * (qx * qx + qy * qy))))


_UNIT_CORNERS = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)


def target_points_world(target: Drone, state: DroneState) -> np.ndarray:
    """World points bounding the target's visible geometry (airframe corners, and the
    hanging payload's box wherever it has swung to)."""
    pts = target.built.extent_array @ _rotation(state.quaternion).T + state.position
    if target.built.payload_link >= 0:
        com = p.getLinkState(target.body_id, target.built.payload_link, physicsClientId=target.client)[0]
        half = 0.5 * float(np.linalg.norm(target.payload.size))
        pts = np.vstack([pts, _UNIT_CORNERS * half + com])
    return pts


def compute_truth(t: float, camera: Camera, cam_pose: CameraPose, observer: DroneState, target_drone: Drone,
                  target: DroneState, exact: bool = False, hide: HideFn | None = None) -> Truth:
    """Truth for ``target_drone`` seen by ``camera`` at ``cam_pose``.

    The box is projected from the airframe's bounding points (cheap, slightly loose). With
    ``exact=True`` a small region around it is rendered and the box, the visible pixel count
    and occlusion come from the segmentation mask; ``hide`` (a context manager factory that
    makes bodies invisible, :meth:`World.hidden`) lets the occluders be removed to count the
    pixels the target would cover without them.
    """
    ox, oy, oz = observer.position
    tx, ty, tz = target.position
    qx, qy, qz, qw = observer.quaternion
    yaw = math.atan2(2 * (qx * qy + qw * qz), 1 - 2 * (qy * qy + qz * qz))
    c, s = math.cos(yaw), math.sin(yaw)
    dx, dy, dz = tx - ox, ty - oy, tz - oz
    ov, tv = observer.velocity, target.velocity
    vx, vy, vz = tv[0] - ov[0], tv[1] - ov[1], tv[2] - ov[2]
    rel_pos = (c * dx + s * dy, -s * dx + c * dy, dz)
    rel_vel = (c * vx + s * vy, -s * vx + c * vy, vz)
    # the target's bounding points in the camera frame: p_c = Rc^T (Rt p_b + t - c)
    rc = cam_pose.rotation
    m = rc.T @ _rotation(target.quaternion)
    offset = rc.T @ (np.asarray(target.position) - cam_pose.position)
    xc, yc, zc = offset.tolist()  # the target centre
    distance = math.sqrt(xc * xc + yc * yc + zc * zc)
    azimuth = math.atan2(xc, zc)
    elevation = math.atan2(-yc, math.hypot(xc, zc))
    points = target_drone.built.extent_array @ m.T + offset
    if target_drone.built.payload_link >= 0:
        swing = target_points_world(target_drone, target)[8:]
        points = np.vstack([points, (swing - cam_pose.position) @ rc])
    box, truncated = camera.box_of_camera_points(points)
    visible, fraction, occluded = None, 1.0, False
    if exact and box is not None:
        min_depth = max(float(points[:, 2].min()), camera.config.near)
        measured = camera.exact_box(cam_pose, box, target_drone.body_id, min_depth)
        if measured is None:
            box, visible = None, 0
        else:
            box, visible = measured.box, measured.visible_pixels
            if measured.occluders:
                occluded = True
                if hide is not None:
                    with hide(measured.occluders):
                        clear = camera.exact_box(cam_pose, box, target_drone.body_id, min_depth, margin=8)
                    if clear is not None:
                        fraction = min(1.0, visible / clear.visible_pixels)
    return Truth(t=t, observer=observer, target=target, camera_position=cam_pose.position, distance=distance,
                 azimuth=azimuth, elevation=elevation, box=box, truncated=truncated, rel_pos_heading=rel_pos,
                 rel_vel_heading=rel_vel, observer_yaw=yaw, visible_pixels=visible, visible_fraction=fraction,
                 occluded=occluded, exact=exact)
