"""What the ground sensors alone know before the observer sees anything: the radar cue with and without
the ground pan-tilt camera (``scripts/ground_camera_cue.py``).

Each episode is the ``radar_cue`` scenario (the target 300-400 m from the radar and the camera beside it)
with the observer hovering and facing away, so its own camera never sees the target: every belief comes
from the radar and, in the paired run of the same seed, the ground camera. The pair shares the target's
start, path, world and weather, and the other sensors' noise: the ground camera draws from a stream of
its own. Per episode: the belief's 3D / horizontal / vertical error after ``settle_s``, how often the ground
camera had the target in its image and detected it, its box width, and the payload belief from its crops.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from tqdm import tqdm

from cuav_env.config import EnvConfig
from cuav_env.envs.pursuit import PursuitEnv
from cuav_env.recording import PAYLOAD_DECISION
from cuav_env.sensing import TARGET_ID
from perception.validation import ConfigError

FACING_AWAY = (0.0, 0.0, 30.0, math.pi)
"""Observer start (x, y, z, yaw): the radar_cue targets are east of it, its camera looks west."""
ZERO_ACTION = np.zeros(4, dtype=np.float32)


@dataclass(frozen=True)
class CueCase:
    """One episode's conditions."""

    model: str
    payload: str
    world: str
    weather: str
    seed: int


def cases(models: Sequence[str], payloads: Sequence[str], worlds: Sequence[str], weathers: Sequence[str],
          episodes: int, seed: int) -> list[CueCase]:
    """Every model x payload x world, ``episodes`` times each. The weather is a Latin square over the worlds:
    each (model, payload, repeat) block shifts it by one, so with at least as many blocks as weathers every
    world meets every weather (as evenly as the counts allow) and neither stands in for the other."""
    out = []
    blocks = itertools.product(models, payloads, range(episodes))
    for b, (model, payload, _) in enumerate(blocks):
        for w, world in enumerate(worlds):
            out.append(CueCase(model, payload, world, weathers[(w + b) % len(weathers)], seed + len(out)))
    return out


def _errors(est: Any, target: Any) -> tuple[float, float, float] | None:
    if est is None:
        return None
    d = np.asarray(est, dtype=float) - np.asarray(target, dtype=float)
    return float(np.linalg.norm(d)), float(math.hypot(d[0], d[1])), float(abs(d[2]))


def run_case(case: CueCase, ground_camera: str | None, perception: str, seconds: float, settle_s: float,
             control_hz: float = 30.0) -> dict[str, Any]:
    """One episode of ``case`` with the ground camera preset ``ground_camera`` (None: radar alone)."""
    config = EnvConfig.from_dict({"scenario": "radar_cue", "perception": perception, "world": case.world,
                                  "weather": case.weather, "ground_camera": ground_camera, "control_hz": control_hz,
                                  "target": {"model": case.model, "payload": case.payload}})
    env = PursuitEnv(config)
    try:
        _, info = env.reset(seed=case.seed, options={"observer_start": FACING_AWAY})
        errors, frames, in_image, detected, widths, ranges, observer_seen = [], 0, 0, 0, [], [], 0
        prob, decision_s, decision = 0.5, None, None
        t0 = info["time"]
        for _ in range(config.steps_in(seconds)):
            _, _, _, _, info = env.step(ZERO_ACTION)
            t = info["time"] - t0
            est = info["estimate"]
            observer_seen += bool(est.get("in_view"))
            g = info.get("ground_camera")
            inputs = env.estimator.last_inputs
            if g is not None and inputs is not None and inputs.ground is not None:
                frames += 1
                frame = g["frame"]
                in_image += bool(frame["in_view"])
                ranges.append(frame["distance"])
                if frame["in_view"]:
                    widths.append(frame["box"][2] - frame["box"][0])
                detected += any(d.truth_id == TARGET_ID for d in inputs.ground.detections)
            if est.get("has_track"):
                prob = float(est["payload_prob"])
                if decision_s is None and max(prob, 1.0 - prob) >= PAYLOAD_DECISION:
                    decision_s, decision = t, prob > 0.5
            if t >= settle_s:
                e = _errors(est.get("position"), info["truth"]["target_position"])
                errors.append((math.nan,) * 3 if e is None else e)
        loaded = case.payload != "none"
        e = np.asarray(errors, dtype=float).reshape(-1, 3)
        tracked = np.isfinite(e[:, 0])
        rmse = [float(np.sqrt(np.mean(e[tracked, i] ** 2))) if tracked.any() else None for i in range(3)]
        return {
            **case.__dict__, "ground_camera": ground_camera,
            "observer_distance_m": float(info["truth"]["distance"]),  # at the end
            "ground_distance_m": float(np.median(ranges)) if ranges else None,  # from the ground camera, median
            "tracked_fraction": float(tracked.mean()) if len(tracked) else 0.0,
            "error_rmse_m": rmse[0], "horizontal_rmse_m": rmse[1], "vertical_rmse_m": rmse[2],
            "error_median_m": float(np.median(e[tracked, 0])) if tracked.any() else None,
            "ground_frames": frames, "ground_in_image_fraction": in_image / frames if frames else None,
            "ground_detected_fraction": detected / frames if frames else None,
            "ground_box_width_px": float(np.median(widths)) if widths else None,
            "observer_saw_target_steps": observer_seen,
            "final_payload_prob": prob, "payload_decision_s": decision_s,
            "payload_decision_right": None if decision is None else float(decision == loaded),
            "payload_final_right": None if prob == 0.5 else float((prob > 0.5) == loaded),
        }
    finally:
        env.close()


def _mean(rows: Sequence[dict[str, Any]], key: str) -> dict[str, Any]:
    v = np.array([r[key] for r in rows if r.get(key) is not None], dtype=float)
    return {"n": int(len(v)), "mean": float(v.mean()) if len(v) else None,
            "median": float(np.median(v)) if len(v) else None}


SUMMARY_KEYS = ("ground_distance_m", "error_rmse_m", "horizontal_rmse_m", "vertical_rmse_m", "error_median_m",
                "tracked_fraction", "ground_in_image_fraction", "ground_detected_fraction", "ground_box_width_px",
                "payload_decision_s", "payload_decision_right", "payload_final_right")


def summarise(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Per arm (radar alone / with the ground camera): overall and by model, payload, world and weather."""
    out: dict[str, Any] = {}
    for arm in sorted({str(r["ground_camera"]) for r in rows}):
        mine = [r for r in rows if str(r["ground_camera"]) == arm]
        block: dict[str, Any] = {"episodes": len(mine), "overall": {k: _mean(mine, k) for k in SUMMARY_KEYS}}
        for by in ("model", "payload", "world", "weather"):
            block[f"by_{by}"] = {v: {k: _mean([r for r in mine if r[by] == v], k) for k in SUMMARY_KEYS}
                                 for v in sorted({r[by] for r in mine})}
        out["radar_only" if arm == "None" else f"ground_camera_{arm}"] = block
    return out


def evaluate_cue(cases_: Sequence[CueCase], ground_camera: str = "default", perception: str = "learned",
                 seconds: float = 8.0, settle_s: float = 2.0, progress: bool = True) -> dict[str, Any]:
    """Every case twice, radar alone and with ``ground_camera``; returns the episodes and their summary."""
    if not cases_:
        raise ConfigError("cases", "[] is not allowed; give at least one episode")
    if not 0 <= settle_s < seconds:
        raise ConfigError("settle_s", f"{settle_s!r} is not allowed; expected 0 <= settle_s < seconds ({seconds!r})")
    start = time.perf_counter()
    rows = []
    runs = [(c, arm) for c in cases_ for arm in (None, ground_camera)]
    for case, arm in tqdm(runs, desc="cue episodes", unit="episode", disable=not progress):
        rows.append(run_case(case, arm, perception, seconds, settle_s))
    return {"episodes": rows, "summary": summarise(rows), "wall_s": time.perf_counter() - start}
