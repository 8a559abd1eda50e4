"""Scripted chase policies: map the env's observation vector to an action.

They read the observation by field name (``cuav_env.envs.spaces.OBS_INDEX``), so they work
unchanged whether the target part comes from the truth (oracle) or from the tracker.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cuav_env.envs.spaces import OBS_FIELDS, OBS_INDEX

_SCALE = {name: scale for name, _, scale in OBS_FIELDS}


def _get(obs: np.ndarray, name: str) -> float:
    return float(obs[OBS_INDEX[name]]) * _SCALE[name]


def _clip(x: float) -> float:
    return max(-1.0, min(1.0, x))


def standoff_for(band: tuple[float, float]) -> float:
    """The range :class:`PurePursuit` holds for a reward stand-off band: 2.5 m nearer than its middle
    (the range estimate's spread keeps it inside the band on both sides)."""
    return (band[0] + band[1]) / 2.0 - 2.5


@dataclass
class HoverAndWatch:
    """Hold position and keep the target centred by turning (yaw) only."""

    yaw_gain: float = 1.5
    max_yaw_rate: float = math.radians(180.0)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        bearing = math.atan2(_get(obs, "target_pos_left"), _get(obs, "target_pos_fwd"))
        yaw = self.yaw_gain * bearing / self.max_yaw_rate if _get(obs, "target_has_track") > 0.5 else 0.0
        return np.array([0.0, 0.0, 0.0, _clip(yaw)], dtype=np.float32)


@dataclass
class PurePursuit:
    """Fly toward the target and hold ``standoff`` m behind it on the line of sight.

    Velocity command = target velocity (feed-forward) + ``gain`` x range error along the
    line of sight; altitude matched to the target plus ``height_offset``; yaw keeps the
    target on the optical axis. Normalisation constants are the observer's limits.
    """

    standoff: float = 25.0
    gain: float = 0.6
    height_offset: float = 0.0
    yaw_gain: float = 2.0
    max_speed: float = 22.0
    max_climb: float = 8.0
    max_descent: float = 5.0
    max_yaw_rate: float = math.radians(180.0)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        if _get(obs, "target_has_track") < 0.5:  # nothing known: hover and turn slowly to search
            return np.array([0.0, 0.0, 0.0, 0.3], dtype=np.float32)
        fwd, left, up = _get(obs, "target_pos_fwd"), _get(obs, "target_pos_left"), _get(obs, "target_pos_up")
        tv = (_get(obs, "target_vel_fwd") + _get(obs, "own_vel_fwd"),
              _get(obs, "target_vel_left") + _get(obs, "own_vel_left"),
              _get(obs, "target_vel_up") + _get(obs, "own_vel_up"))
        horiz = math.hypot(fwd, left)
        ux, uy = (fwd / horiz, left / horiz) if horiz > 1e-6 else (1.0, 0.0)
        err = horiz - self.standoff
        vx = tv[0] + self.gain * err * ux
        vy = tv[1] + self.gain * err * uy
        vz = tv[2] + self.gain * (up - self.height_offset)
        bearing = math.atan2(left, fwd)
        return np.array([
            _clip(vx / self.max_speed), _clip(vy / self.max_speed),
            _clip(vz / (self.max_climb if vz >= 0 else self.max_descent)),
            _clip(self.yaw_gain * bearing / self.max_yaw_rate),
        ], dtype=np.float32)
