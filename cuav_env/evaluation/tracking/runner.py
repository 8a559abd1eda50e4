"""Running one evaluation episode (:func:`run_episode`): the default pipeline inside the env, and the
camera-only and radar-only pipelines fed the same sensor data, recorded step by step."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from cuav_env.envs.pursuit import PursuitEnv
from cuav_env.evaluation.tracking.episode import (
    DURATION_S,
    EVAL_RADAR,
    OBSERVER_START,
    PATTERNS,
    START_RANGE_M,
    TARGET_ALTITUDE,
    VARIANTS,
    EpisodeRecord,
)
from cuav_env.recording import position_nees
from cuav_env.scenarios.behaviours import make_behaviour
from cuav_env.sensing import TARGET_ID, TARGET_RCS_M2, SensorEstimator
from perception.pipeline import Perception

DISTANCE_MODELS = ("learned", "classical")


def _learned_distance(weights: str | None) -> Any:
    from perception.learned import DEFAULT_DISTANCE, LearnedDistance

    return LearnedDistance(weights or DEFAULT_DISTANCE)


def _target_yaw(seed: int, pattern: str) -> float:
    rng = np.random.default_rng([seed, PATTERNS.index(pattern)])
    return float(rng.uniform(-math.pi, math.pi))


def run_episode(pattern: str, seed: int, navigation: str = "consumer", *,
                policy: Callable[[np.ndarray], np.ndarray] | None = None, seconds: float | None = None,
                detector: str = "default", radar: dict[str, Any] | None = None, target: str = "phantom",
                perception: dict[str, Any] | None = None, distance: str = "learned",
                distance_weights: str | None = None) -> EpisodeRecord:
    """One episode of ``pattern``; ``policy`` flies the observer (None: hover).

    ``distance``: the camera range, ``"learned"`` (the regressor on full-resolution patches,
    ``distance_weights`` or the shipped ones) or ``"classical"`` (focal length, assumed width).
    """
    if pattern not in PATTERNS:
        raise ValueError(f"pattern: {pattern!r} is not allowed; choose one of {list(PATTERNS)}")
    if pattern == "chase" and policy is None:
        raise ValueError("policy: None is not allowed for pattern 'chase'; pass the chasing policy")
    if seconds is not None and not seconds > 0:
        raise ValueError(f"seconds: {seconds!r} is not allowed; expected > 0 or None")
    if distance not in DISTANCE_MODELS:
        raise ValueError(f"distance: {distance!r} is not allowed; choose one of {list(DISTANCE_MODELS)}")
    radar = EVAL_RADAR if radar is None else radar
    env = PursuitEnv(scenario="chase" if pattern == "chase" else "approach_retreat", perception="classical",
                     navigation=navigation, detector=detector, target={"model": target})
    regressor = _learned_distance(distance_weights) if distance == "learned" else None
    est = SensorEstimator(navigation, detector, radar, perception, target_rcs=TARGET_RCS_M2.get(target, 0.05),
                          distance=regressor)
    env.estimator = est
    shadows = {"camera_only": Perception(est.perception_config.replace(use_radar=False), distance=regressor),
               "radar_only": Perception(est.perception_config.replace(use_camera=False), distance=regressor)}
    pipelines = {"fused": est.perception, **shadows}
    options = None
    if pattern != "chase":
        if pattern != "approach_retreat":
            env.behaviour = make_behaviour(pattern, env.config.target.speed)
        options = {"observer_start": OBSERVER_START,
                   "target_start": (START_RANGE_M[pattern], 0.0, TARGET_ALTITUDE, _target_yaw(seed, pattern))}
    steps = env.config.steps_in(seconds if seconds is not None else DURATION_S[pattern])
    rec = EpisodeRecord(pattern, seed, navigation)
    rows: dict[str, list] = {k: [] for k in ("t", "target", "observer", "speed", "raw_t", "raw", "raw_rel",
                                             "raw_target", "raw_observer", "radar", "radar_target")}
    est_rows: dict[str, list] = {v: [] for v in VARIANTS}
    in_view_rows: list[bool] = []
    rel_rows: dict[str, list] = {v: [] for v in VARIANTS}
    nees_rows: dict[str, list] = {v: [] for v in VARIANTS}
    truths: dict[float, tuple] = {}

    def record(info: dict[str, Any]) -> None:
        tr = info["truth"]
        t = float(tr["t"])
        tgt, ob = np.asarray(tr["target_position"]), np.asarray(tr["observer_position"])
        truths[t] = (tgt, ob)
        rows["t"].append(t)
        rows["target"].append(tgt)
        rows["observer"].append(ob)
        rows["speed"].append(float(np.linalg.norm(tr["target_velocity"])))
        inp = est.last_inputs
        if inp is not None:
            for p in shadows.values():
                inp.feed(p)
            if inp.frame is not None and inp.result is not None and inp.frame.t in truths:
                own = est.perception.own_state(inp.frame.t)
                for o in inp.result.observations:
                    if o.detection.truth_id == TARGET_ID and own is not None:
                        z = o.uncalibrated_position  # the camera alone: no radar-learnt range scale
                        rows["raw_t"].append(inp.frame.t)
                        rows["raw"].append(z)
                        rows["raw_rel"].append(z - own[0])
                        rows["raw_target"].append(truths[inp.frame.t][0])
                        rows["raw_observer"].append(truths[inp.frame.t][1])
            if inp.radar is not None:
                for m in inp.radar[1]:
                    if m.truth_id == TARGET_ID:
                        rows["radar"].append(m.z)
                        rows["radar_target"].append(tgt)
        for v, p in pipelines.items():
            te = p.estimate(t)
            own = p.own_state(t)
            if v == "fused":
                in_view_rows.append(bool(te is not None and te.confirmed and te.in_view))
            if te is None or not te.confirmed or own is None:
                est_rows[v].append(np.full(3, np.nan))
                rel_rows[v].append(np.full(3, np.nan))
                nees_rows[v].append(math.nan)
            else:
                est_rows[v].append(te.position)
                rel_rows[v].append(te.position - own[0])
                nees_rows[v].append(position_nees(te.position, tgt, te.world_covariance))
        for old in [k for k in truths if k < t - 0.5]:
            del truths[old]

    obs, info = env.reset(seed=seed, options=options)
    for p in shadows.values():
        p.reset()
    record(info)
    rec.yaw_bias_deg = float(math.degrees(est.nav.attitude_bias[2]))
    zero = np.zeros(4, dtype=np.float32)
    wall = 0.0
    for _ in range(steps):
        action = policy(obs) if policy is not None else zero
        t0 = time.perf_counter()
        obs, _, terminated, truncated, info = env.step(action)
        wall += time.perf_counter() - t0
        record(info)
        rec.steps += 1
        if terminated or truncated:
            rec.crashed = info.get("crash")
            break
    env.close()
    rec.wall_s = wall
    rec.t = np.asarray(rows["t"])
    rec.target, rec.observer = np.asarray(rows["target"]), np.asarray(rows["observer"])
    rec.target_speed = np.asarray(rows["speed"])
    rec.est = {v: np.asarray(est_rows[v]).reshape(-1, 3) for v in VARIANTS}
    rec.est_rel = {v: np.asarray(rel_rows[v]).reshape(-1, 3) for v in VARIANTS}
    rec.nees = {v: np.asarray(nees_rows[v], dtype=float) for v in VARIANTS}
    rec.in_view = np.asarray(in_view_rows, dtype=bool)
    rec.raw_t = np.asarray(rows["raw_t"])
    for key in ("raw", "raw_rel", "raw_target", "raw_observer", "radar", "radar_target"):
        setattr(rec, key, np.asarray(rows[key]).reshape(-1, 3))
    return rec
