"""Where a team's observer/target pairs start (:class:`~cuav_env.envs.team.TeamPursuitEnv`).

Pair 0 starts as the single-observer env's does (its observer at the origin, its target drawn from the
scenario preset). Each further observer starts at a uniform point within ``spread_m`` of the first, at the
observer's start height above whatever is under it, facing as the preset says; its target is drawn from the
preset relative to it. Draws are repeated (up to ``START_TRIES``) while an observer is closer than
``spacing_m`` to another observer, or any drone closer than ``MIN_SEPARATION_M`` to another; the draw that
came nearest to that is kept otherwise. A target that flies a drawn path starts on its path with its
observer behind it (:func:`~cuav_env.scenarios.presets.path_start`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from cuav_env.envs.intruders import MIN_SEPARATION_M, START_TRIES
from cuav_env.scenarios.behaviours import Behaviour, FollowPath
from cuav_env.scenarios.presets import ScenarioPreset, path_start, sample_start, sample_target_start


@dataclass(frozen=True)
class PairStart:
    """One pair's start: positions (m, world frame) and yaws (rad)."""

    observer: np.ndarray
    observer_yaw: float
    target: np.ndarray
    target_yaw: float


def _gap(pos: np.ndarray, others: Sequence[np.ndarray]) -> float:
    return min((float(np.linalg.norm(pos - q)) for q in others), default=math.inf)


def draw_pair_starts(preset: ScenarioPreset, rng: np.random.Generator, behaviours: Sequence[Behaviour],
                     observer_altitude: float, spacing_m: float, spread_m: float,
                     lift: Callable[[np.ndarray], np.ndarray], clearance: Callable[[float, float], float]
                     ) -> list[PairStart]:
    """One start per target behaviour in ``behaviours`` (pair ``i`` flies ``behaviours[i]``)."""
    starts: list[PairStart] = []
    for i, behaviour in enumerate(behaviours):
        if i == 0:  # drawn even for a drawn path, as the single-observer env draws it (the same stream after it)
            obs, obs_yaw, tgt, tgt_yaw = sample_start(preset, rng, observer_altitude)
            start = PairStart(lift(obs), obs_yaw, lift(tgt), tgt_yaw)
        if isinstance(behaviour, FollowPath):
            start = PairStart(*path_start(behaviour.points, clearance))
        elif i > 0:
            start = _draw_pair(preset, rng, starts, observer_altitude, spacing_m, spread_m, lift)
        starts.append(start)
    return starts


def _draw_pair(preset: ScenarioPreset, rng: np.random.Generator, taken: Sequence[PairStart],
               observer_altitude: float, spacing_m: float, spread_m: float,
               lift: Callable[[np.ndarray], np.ndarray]) -> PairStart:
    centre = taken[0].observer
    observers = [s.observer for s in taken]
    drones = observers + [s.target for s in taken]
    best: tuple[float, PairStart] | None = None
    for _ in range(START_TRIES):
        r, a = spread_m * math.sqrt(rng.uniform()), rng.uniform(-math.pi, math.pi)
        obs = lift(np.array([centre[0] + r * math.cos(a), centre[1] + r * math.sin(a), observer_altitude]))
        obs_yaw = math.radians(rng.uniform(*preset.observer_yaw_deg))
        drawn, tgt_yaw = sample_target_start(preset, rng, obs, obs_yaw)
        tgt = lift(drawn)
        score = min(_gap(obs, observers) / spacing_m if spacing_m > 0 else math.inf,
                    _gap(obs, drones) / MIN_SEPARATION_M, _gap(tgt, drones) / MIN_SEPARATION_M)
        if best is None or score > best[0]:
            best = (score, PairStart(obs, obs_yaw, tgt, tgt_yaw))
        if score >= 1.0:
            break
    assert best is not None
    return best[1]
