"""What one observer's step makes of its truth and estimate: image motion, crash check, observation.

Pure functions shared by :class:`~cuav_env.envs.pursuit.PursuitEnv` (one observer) and
:class:`~cuav_env.envs.team.TeamPursuitEnv` (one observer per target); each observer's memory between
steps (last image position, previous action, last time seen) is kept by the env that owns it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from cuav_env.config import RewardConfig
from cuav_env.drones.drone import DroneState
from cuav_env.envs.rewards import pursuit_reward
from cuav_env.envs.spaces import TIME_SINCE_SEEN_CAP, scale_observation
from cuav_env.envs.views import crop_around
from cuav_env.estimation import Estimate, world_to_heading
from cuav_env.sensors.camera import Camera, CameraPose, ImageEffects
from cuav_env.truth import Truth
from cuav_env.world import World
from perception.camera_model import Intrinsics

CRASH_ALTITUDE = 0.3  # m above ground: the observer's legs touch down
MAX_TILT_COS = math.cos(math.radians(80.0))
MAX_MOTION_BLUR_PX = 100.0
"""Longest motion-blur streak (full-resolution px): a target passing beside the lens projects far outside the
image, where its image motion is meaningless (it once asked for a 120,000 px kernel)."""

Box = tuple[float, float, float, float]
UV = tuple[float, float]
Action = tuple[float, float, float, float]


def image_motion(camera: Camera, cam_pose: CameraPose, position: Sequence[float], previous_uv: UV | None,
                 exposure_frames: float) -> tuple[UV, UV | None]:
    """Motion blur (px) of a point's image since the last frame, scaled by ``exposure_frames`` (exposure time
    over the frame period) and capped at ``MAX_MOTION_BLUR_PX``; and the point's image position now (None
    behind the camera), the next call's ``previous_uv``."""
    uv, z = camera.project(np.asarray([position]), cam_pose)
    now = (float(uv[0][0]), float(uv[0][1])) if z[0] > 0 else None
    if previous_uv is None or now is None:
        return (0.0, 0.0), now
    bx, by = (now[0] - previous_uv[0]) * exposure_frames, (now[1] - previous_uv[1]) * exposure_frames
    scale = min(1.0, MAX_MOTION_BLUR_PX / max(math.hypot(bx, by), 1e-12))
    return (bx * scale, by * scale), now


def box_uv(intrinsics: Intrinsics, box: Box | None) -> UV:
    """A box's centre in [-1, 1] image coordinates (0, 0 without a box)."""
    if box is None:
        return 0.0, 0.0
    x0, y0, x1, y1 = box
    return (0.5 * (x0 + x1) - intrinsics.cx) / (0.5 * intrinsics.width), \
        (0.5 * (y0 + y1) - intrinsics.cy) / (0.5 * intrinsics.height)


def crash_reason(world: World, observer_span: float, observer: DroneState,
                 bodies: Sequence[tuple[float, DroneState]]) -> str | None:
    """Why the observer has crashed (``ground``, ``obstacle``, ``tilt``, ``collision`` with one of ``bodies``,
    each given as (span, state)), or None."""
    ox, oy, oz = observer.position
    if oz - world.ground_height(ox, oy) < CRASH_ALTITUDE:
        return "ground"
    if oz - world.clearance(ox, oy) < CRASH_ALTITUDE:
        return "obstacle"  # a tree, rock or building
    q = observer.quaternion
    if 1.0 - 2.0 * (q[0] * q[0] + q[1] * q[1]) < MAX_TILT_COS:
        return "tilt"
    return "collision" if collided_with(observer_span, observer, bodies) is not None else None


def collided_with(observer_span: float, observer: DroneState, bodies: Sequence[tuple[float, DroneState]]
                  ) -> int | None:
    """The index in ``bodies`` ((span, state) each) of the first drone the observer touches, or None."""
    ox, oy, oz = observer.position
    for k, (span, state) in enumerate(bodies):
        reach = 0.5 * (observer_span + span)
        tp = state.position
        if (ox - tp[0]) ** 2 + (oy - tp[1]) ** 2 + (oz - tp[2]) ** 2 < reach * reach:
            return k
    return None


def step_reward(config: RewardConfig, intrinsics: Intrinsics, truth: Truth, action: Action, prev_action: Action,
                crashed: str | None, crash_charged: bool) -> tuple[float, dict[str, float], bool]:
    """The step's reward and its terms (the crash penalty once: ``crash_charged`` says it was), and whether
    the crash has been charged after this step."""
    box_u, box_v = box_uv(intrinsics, truth.box)
    reward, terms = pursuit_reward(config, in_view=truth.in_view, box_u=box_u, box_v=box_v, distance=truth.distance,
                                   action=action, prev_action=prev_action,
                                   crashed=crashed is not None and not crash_charged)
    return float(reward), terms, crash_charged or crashed is not None


def observation_vector(world: World, intrinsics: Intrinsics, truth: Truth, est: Estimate,
                       prev_action: Action, last_seen_t: float) -> np.ndarray:
    """The vector observation. Target part from the estimate; observer part from the navigation's estimate
    where the estimate carries one (sensor modes: velocity and attitude), else, and for the yaw rate and the
    height above ground (the flight controller's gyro and altimeter, taken as exact), from the truth."""
    box_u, box_v = box_uv(intrinsics, est.box)
    width = (est.box[2] - est.box[0]) if est.box is not None else 0.0
    obs_state = truth.observer
    if est.own_vel_heading is not None:  # sensor modes set the three together
        own_vel, roll, pitch = est.own_vel_heading, est.own_roll, est.own_pitch
    else:
        q = obs_state.quaternion
        own_vel = world_to_heading(obs_state.velocity, truth.observer_yaw)
        roll = math.atan2(2 * (q[3] * q[0] + q[1] * q[2]), 1 - 2 * (q[0] * q[0] + q[1] * q[1]))
        pitch = math.asin(max(-1.0, min(1.0, 2 * (q[3] * q[1] - q[2] * q[0]))))
    ox, oy, oz = obs_state.position
    values = [
        *est.rel_pos_heading, *est.rel_vel_heading, *est.pos_std_heading, *est.vel_std_heading,
        1.0 if est.in_view else 0.0, box_u, box_v, width,
        min(TIME_SINCE_SEEN_CAP, est.t - last_seen_t),
        est.payload_prob,
        1.0 if est.has_track else 0.0,
        *own_vel,
        roll, pitch, obs_state.angular_velocity[2],
        oz - world.ground_height(ox, oy),
        *prev_action,
    ]
    return scale_observation(values)


def observation(mode: str, vector: np.ndarray, camera: Camera, cam_pose: CameraPose, effects: ImageEffects,
                box: Box | None, image_size: tuple[int, int], crop_size: int) -> np.ndarray | dict[str, np.ndarray]:
    """The observation in ``obs_mode`` ``mode``: the vector, the onboard image, or both a vector and a square
    crop around the estimate's box (black without one)."""
    if mode == "vector":
        return vector
    if mode == "image":
        return camera.render(cam_pose, size=image_size, effects=effects).rgb
    crop = np.zeros((crop_size, crop_size, 3), dtype=np.uint8)
    if box is not None:
        crop = crop_around(camera, cam_pose, box, crop_size, effects)
    return {"vector": vector, "crop": crop}
