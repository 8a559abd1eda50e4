"""Deterministic plan of one sequence: conditions and start geometry from (seed, index).

A sequence is the same whatever was generated before it, which is what makes generation
resumable and lets a split by sequence be reproduced exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cuav_env.config import NAMED_COLORS
from cuav_env.dataset.config import VIEW_ELEVATION_DEG, DatasetConfig
from perception.camera_model import Intrinsics
from perception.geometry import R_FLU_FROM_OPTICAL, euler_to_matrix

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class SequencePlan:
    """Everything needed to fly and film one sequence."""

    index: int
    model: str
    payload: str
    color_name: str
    world: str
    weather: str
    view: str
    mount: str
    distance: float
    tilt_deg: float  # camera pitch relative to the mount (negative looks down)
    observer_position: Vec3
    observer_yaw: float
    observer_roll: float
    observer_pitch: float
    observer_velocity: Vec3
    target_position: Vec3
    target_yaw: float
    target_velocity: Vec3
    swing: tuple[float, float]
    rng_seed: int  # seeds the conditions (sun, weather particles) of this sequence

    @property
    def loaded(self) -> bool:
        return self.payload != "none"

    @property
    def color(self) -> tuple[float, float, float]:
        return NAMED_COLORS[self.color_name]


def _pick(rng: np.random.Generator, options: tuple[str, ...]) -> str:
    return options[int(rng.integers(len(options)))]


def _camera_rotation(yaw: float, roll: float, pitch: float, tilt: float, mount: str) -> np.ndarray:
    base = euler_to_matrix(0.0, 0.0, yaw) if mount == "gimbal" else euler_to_matrix(roll, pitch, yaw)
    return base @ euler_to_matrix(0.0, -tilt, 0.0) @ R_FLU_FROM_OPTICAL


def _ray_elevation(rot: np.ndarray, ray_cam: np.ndarray) -> float:
    d = rot @ ray_cam
    return math.atan2(d[2], math.hypot(d[0], d[1]))


def _solve_tilt(elevation: float, ray_cam: np.ndarray, yaw: float, roll: float, pitch: float, mount: str) -> float:
    """Camera tilt (rad) that puts the pixel's ray at ``elevation`` (bisection: monotonic)."""
    lo, hi = math.radians(-89.0), math.radians(89.0)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if _ray_elevation(_camera_rotation(yaw, roll, pitch, mid, mount), ray_cam) < elevation:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


BORDER_SPAN_M = 0.5
"""The airframe span (m) by which :func:`_on_border` sizes how far a target's centre lies from the edge."""


def _on_border(rng: np.random.Generator, p: float, k: Intrinsics, distance: float, u: float, v: float
               ) -> tuple[float, float]:
    """With chance ``p``, the planned image position (u, v) moved onto a random image edge: the
    target's centre from a quarter of its apparent span outside the edge to half of it inside, so
    that the edge cuts its box (a target that ends up out of view is skipped like any other)."""
    if rng.random() >= p:
        return u, v
    half = 0.5 * k.fx * BORDER_SPAN_M / distance
    inset = float(rng.uniform(-0.5, 1.0)) * half
    edge = int(rng.integers(4))
    if edge < 2:
        return (inset if edge == 0 else k.width - inset), v
    return u, (inset if edge == 2 else k.height - inset)


def plan_sequence(cfg: DatasetConfig, index: int) -> SequencePlan:
    """The plan of sequence ``index``. Drone type cycles fastest and loaded/unloaded next, so
    every block of 2 x len(models) sequences holds each (type, loaded) pair once."""
    rng = np.random.default_rng([cfg.seed, index])
    n_models = len(cfg.models)
    model = cfg.models[index % n_models]
    loaded_kinds = tuple(k for k in cfg.payloads if k != "none")
    if "none" in cfg.payloads and loaded_kinds:
        payload = _pick(rng, loaded_kinds) if (index // n_models) % 2 else "none"
    else:
        payload = _pick(rng, cfg.payloads)
    color = _pick(rng, cfg.colors)
    world, weather, view, mount = (_pick(rng, cfg.worlds), _pick(rng, cfg.weathers), _pick(rng, cfg.views),
                                   _pick(rng, cfg.mounts))
    distance = float(rng.uniform(*cfg.distance_m))
    elevation = math.radians(rng.uniform(*VIEW_ELEVATION_DEG[view]))
    k = Intrinsics.from_hfov(cfg.camera.width, cfg.camera.height, cfg.camera.hfov_deg)
    u = rng.uniform(0.08, 0.92) * k.width
    v = rng.uniform(0.1, 0.9) * k.height
    if cfg.border_p > 0:  # its own stream: every other draw stays that of the same seed without it
        u, v = _on_border(np.random.default_rng([cfg.seed, index, 1]), cfg.border_p, k, distance, u, v)
    ray = np.array([(u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0])
    ray /= np.linalg.norm(ray)
    yaw = float(rng.uniform(-math.pi, math.pi))
    t_max = math.radians(cfg.observer_tilt_deg)
    roll, pitch = (float(a) for a in rng.uniform(-t_max, t_max, size=2)) if mount == "fixed" else (0.0, 0.0)
    tilt = _solve_tilt(elevation, ray, yaw, roll, pitch, mount)
    direction = _camera_rotation(yaw, roll, pitch, tilt, mount) @ ray
    offset = euler_to_matrix(roll, pitch, yaw) @ np.asarray(cfg.camera.offset)
    # altitudes: both drones at least 4 m up, the target usually 10-60 m
    target_alt = float(rng.uniform(10.0, 60.0))
    observer_alt = target_alt - distance * float(direction[2]) - float(offset[2])
    if observer_alt < 4.0:
        target_alt += 4.0 - observer_alt
        observer_alt = 4.0
    xy = rng.uniform(-400.0, 400.0, size=2)  # vary the patch of ground in view
    observer = np.array([xy[0], xy[1], observer_alt])
    target = observer + offset + distance * direction
    speed = float(rng.uniform(0.0, 6.0))
    heading = float(rng.uniform(-math.pi, math.pi))
    target_vel = (speed * math.cos(heading), speed * math.sin(heading), float(rng.uniform(-1.0, 1.0)))
    follow = float(rng.uniform(0.0, 1.0))
    observer_vel = tuple(follow * c for c in target_vel)
    swing = tuple(float(a) for a in rng.uniform(-0.4, 0.4, size=2))
    return SequencePlan(
        index=index, model=model, payload=payload, color_name=color, world=world, weather=weather, view=view,
        mount=mount, distance=distance, tilt_deg=math.degrees(tilt), observer_position=tuple(observer.tolist()),
        observer_yaw=yaw, observer_roll=roll, observer_pitch=pitch, observer_velocity=observer_vel,  # type: ignore[arg-type]
        target_position=tuple(target.tolist()), target_yaw=float(rng.uniform(-math.pi, math.pi)),
        target_velocity=target_vel, swing=swing, rng_seed=int(rng.integers(2**31 - 1)))  # type: ignore[arg-type]
