"""The observation layout and the action mapping, declared once.

The observation is one float32 vector. Each field is a physical quantity divided by its
``scale`` (so typical values are O(1)); ``OBS_FIELDS`` lists (name, unit, scale). The
target part is filled from the truth in ``perception="oracle"`` mode and from the
tracker's belief in the other modes: same layout, so policies trained on one work with
the other.
"""

from __future__ import annotations

import math

import numpy as np
from gymnasium import spaces

OBS_FIELDS: tuple[tuple[str, str, float], ...] = (
    # target relative to the observer, in the observer's heading frame (forward, left, up)
    ("target_pos_fwd", "m", 100.0),
    ("target_pos_left", "m", 100.0),
    ("target_pos_up", "m", 100.0),
    ("target_vel_fwd", "m/s", 20.0),  # target velocity minus observer velocity
    ("target_vel_left", "m/s", 20.0),
    ("target_vel_up", "m/s", 20.0),
    ("target_pos_std_fwd", "m", 10.0),  # 1-sigma uncertainty of the position estimate
    ("target_pos_std_left", "m", 10.0),
    ("target_pos_std_up", "m", 10.0),
    ("target_vel_std_fwd", "m/s", 10.0),
    ("target_vel_std_left", "m/s", 10.0),
    ("target_vel_std_up", "m/s", 10.0),
    ("target_in_view", "0/1", 1.0),  # detected in the current frame
    ("target_box_u", "half-widths", 1.0),  # box centre from the image centre, -1 left .. +1 right
    ("target_box_v", "half-heights", 1.0),  # -1 top .. +1 bottom
    ("target_box_width", "px", 100.0),  # at full resolution
    ("target_time_since_seen", "s", 10.0),  # capped at 10 s
    ("target_payload_prob", "0..1", 1.0),  # belief that the target is loaded
    ("target_has_track", "0/1", 1.0),  # an estimate exists (confirmed track or cue)
    # the observer itself
    ("own_vel_fwd", "m/s", 20.0),
    ("own_vel_left", "m/s", 20.0),
    ("own_vel_up", "m/s", 20.0),
    ("own_roll", "rad", 1.0),
    ("own_pitch", "rad", 1.0),
    ("own_yaw_rate", "rad/s", math.pi),
    ("own_altitude", "m", 100.0),  # above ground
    ("prev_action_fwd", "-1..1", 1.0),
    ("prev_action_left", "-1..1", 1.0),
    ("prev_action_up", "-1..1", 1.0),
    ("prev_action_yaw", "-1..1", 1.0),
)
OBS_NAMES: tuple[str, ...] = tuple(f[0] for f in OBS_FIELDS)
OBS_INDEX: dict[str, int] = {name: i for i, name in enumerate(OBS_NAMES)}
OBS_SCALE = np.array([f[2] for f in OBS_FIELDS], dtype=np.float64)
_INV_SCALE32 = (1.0 / OBS_SCALE).astype(np.float32)
OBS_LIMIT = 10.0  # scaled values are clipped to +-OBS_LIMIT
TIME_SINCE_SEEN_CAP = 10.0

ACTION_FIELDS: tuple[str, ...] = ("vel_fwd", "vel_left", "vel_up", "yaw_rate")


def vector_space() -> spaces.Box:
    return spaces.Box(-OBS_LIMIT, OBS_LIMIT, shape=(len(OBS_FIELDS),), dtype=np.float32)


def observation_space(mode: str = "vector", image_size: tuple[int, int] = (128, 72), crop_size: int = 64
                      ) -> spaces.Space:
    """``vector``: the field vector; ``image``: onboard RGB (h, w, 3) uint8; ``dict``: both the
    vector and a square RGB crop around the target's detection box."""
    if mode == "vector":
        return vector_space()
    if mode == "image":
        w, h = image_size
        return spaces.Box(0, 255, shape=(h, w, 3), dtype=np.uint8)
    if mode == "dict":
        return spaces.Dict({"vector": vector_space(),
                            "crop": spaces.Box(0, 255, shape=(crop_size, crop_size, 3), dtype=np.uint8)})
    raise ValueError(f"obs_mode: {mode!r} is not allowed; choose one of ['vector', 'image', 'dict']")


def action_space() -> spaces.Box:
    return spaces.Box(-1.0, 1.0, shape=(4,), dtype=np.float32)


def scale_observation(values: list[float]) -> np.ndarray:
    """Physical values in ``OBS_FIELDS`` order -> the clipped float32 observation."""
    obs = np.array(values, dtype=np.float32)
    obs *= _INV_SCALE32
    return np.clip(obs, -OBS_LIMIT, OBS_LIMIT, out=obs)


def unscale_observation(obs: np.ndarray) -> dict[str, float]:
    """The observation as physical values keyed by field name (for logs and tests)."""
    return {name: float(v) * scale for (name, _, scale), v in zip(OBS_FIELDS, obs, strict=True)}


def action_to_setpoint(action: tuple[float, float, float, float], yaw: float, max_speed: float, max_climb: float,
                       max_descent: float, max_yaw_rate: float) -> tuple[float, float, float, float]:
    """Normalised action in [-1, 1] (heading frame) -> world velocity set-point and yaw rate.

    forward/left scale to ``max_speed``; up scales to ``max_climb`` (positive) or
    ``max_descent`` (negative); yaw to ``max_yaw_rate`` (rad/s, positive = turn left).
    """
    fwd, left, up, yaw_rate = (max(-1.0, min(1.0, float(a))) for a in action)
    fwd, left = fwd * max_speed, left * max_speed
    up *= max_climb if up >= 0 else max_descent
    c, s = math.cos(yaw), math.sin(yaw)
    return c * fwd - s * left, s * fwd + c * left, up, yaw_rate * max_yaw_rate


def parse_action(action: object) -> tuple[float, float, float, float]:
    """A 4-vector of finite numbers, clipped to [-1, 1]; ValueError naming it otherwise."""
    try:
        arr = np.asarray(action, dtype=np.float64)
        values = arr.reshape(-1).tolist() if arr.shape in ((4,), (1, 4)) else []  # not (2, 2) read as 4
    except (TypeError, ValueError):
        values = []
    if len(values) != 4 or not all(math.isfinite(v) for v in values):
        many = isinstance(action, np.ndarray) and action.ndim > 1
        shown = f"an array of shape {action.shape}" if many else repr(action)
        raise ValueError(f"action: {shown} is not allowed; expected 4 finite values in [-1, 1]")
    return tuple(max(-1.0, min(1.0, v)) for v in values)  # type: ignore[return-value]
