"""Tracking evaluation (``cuav evaluate tracking``): how well the classical pipeline localises the target.

Scenarios (SPEC §6 flight-test patterns, observer hovering at (0, 0, 30 m) facing east, target a
DJI-Phantom-class drone at 30 m altitude with a random heading):

* ``approach_retreat`` — hovers at 20, 35, 45, 60, 70 and 100 m, out and back;
* ``up_down`` / ``left_right`` — hovers 10 m above/below, left/right of a point 35 m away;
* ``turn_in_place`` — one slow turn on the spot 35 m away (its look, hence its box width, changes);
* ``chase`` — the observer chases a target flying random waypoints, flown by a policy given by the
  caller (``chase_policy``; the CLI uses ``policies.scripted.PurePursuit``) from the *estimated*
  observation, i.e. closed loop.

Each episode runs :class:`~cuav_env.sensing.SensorEstimator` (camera + radar, the default
pipeline) inside :class:`~cuav_env.envs.pursuit.PursuitEnv` and feeds the same sensor data to two
more pipelines, camera only and radar only, so the three are compared on identical data. The
ground radar stands at ``EVAL_RADAR`` (150 m behind the observer, looking at the test area; the
env's default radar at the origin would see the close hovers only above its 40° elevation cover).

Quantities (world frame, "as seen from the observer"): the relative vector target − observer; its
length is the range, its azimuth (from east towards north) and elevation (above the horizon) are
the angles. Estimated relative vectors use the observer's *estimated* position (own-position
filter over the GNSS fixes) — what the observer believes; true ones use the true positions.

* **raw** — each camera detection of the target converted on its own (range from the box width,
  angles from the box centre, measured pose): the per-measurement error;
* **tracked** — the default pipeline's confirmed track predicted to each control step;
* **camera_only / radar_only / fused** — the three pipelines' tracks, compared over the steps where
  all three have a confirmed track (``position_rmse_m``: 3D error of the target's world position).

Range is the classical focal-length estimate (``distance_model: "classical"``): a learned
regressor does not exist yet.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cuav_env.envs.pursuit import PursuitEnv
from cuav_env.scenarios.behaviours import ApproachRetreat, make_behaviour
from cuav_env.sensing import TARGET_ID, TARGET_RCS_M2, SensorEstimator
from perception.pipeline import Perception

__all__ = ["EVAL_RADAR", "HOVER_PATTERNS", "PATTERNS", "EpisodeRecord", "evaluate_tracking", "run_episode",
           "write_figures"]

HOVER_PATTERNS = ("approach_retreat", "up_down", "left_right", "turn_in_place")
PATTERNS = (*HOVER_PATTERNS, "chase")
DURATION_S = {"approach_retreat": 100.0, "up_down": 42.0, "left_right": 42.0, "turn_in_place": 18.0, "chase": 60.0}
START_RANGE_M = {"approach_retreat": 20.0, "up_down": 35.0, "left_right": 35.0, "turn_in_place": 35.0}
EVAL_RADAR: dict[str, Any] = {"mounting_location": [-150.0, 0.0, 2.0], "boresight_azimuth_deg": 0.0,
                              "boresight_elevation_deg": 10.0}
VARIANTS = ("fused", "camera_only", "radar_only")
OBSERVER_START = (0.0, 0.0, 30.0, 0.0)
TARGET_ALTITUDE = 30.0
HOLD_SPEED = 0.3  # m/s: the target counts as hovering at a stop below this speed
HOLD_TOLERANCE = 1.5  # m from the stop


@dataclass
class EpisodeRecord:
    """Per-step truth and estimates of one episode, and the raw measurements of the target."""

    pattern: str
    seed: int
    navigation: str
    t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    target: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    observer: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    target_speed: np.ndarray = field(default_factory=lambda: np.zeros(0))
    est: dict[str, np.ndarray] = field(default_factory=dict)  # variant -> (T, 3) world position (nan: no track)
    est_rel: dict[str, np.ndarray] = field(default_factory=dict)  # variant -> (T, 3) relative to own estimate
    in_view: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))  # fused track saw a detection
    raw_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    raw: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # world position of each raw measurement
    raw_rel: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    raw_target: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    raw_observer: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    radar: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    radar_target: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    yaw_bias_deg: float = 0.0
    steps: int = 0
    wall_s: float = 0.0
    crashed: str | None = None

    @property
    def true_rel(self) -> np.ndarray:
        """True target − observer (T, 3)."""
        return self.target - self.observer


def _target_yaw(seed: int, pattern: str) -> float:
    rng = np.random.default_rng([seed, PATTERNS.index(pattern)])
    return float(rng.uniform(-math.pi, math.pi))


def run_episode(pattern: str, seed: int, navigation: str = "consumer", *,
                policy: Callable[[np.ndarray], np.ndarray] | None = None, seconds: float | None = None,
                detector: str = "default", radar: dict[str, Any] | None = None, target: str = "phantom",
                perception: dict[str, Any] | None = None) -> EpisodeRecord:
    """One episode of ``pattern`` with the classical pipeline; ``policy`` flies the observer (None: hover)."""
    if pattern not in PATTERNS:
        raise ValueError(f"pattern: {pattern!r} is not allowed; choose one of {list(PATTERNS)}")
    if pattern == "chase" and policy is None:
        raise ValueError("policy: None is not allowed for pattern 'chase'; pass the chasing policy")
    if seconds is not None and not seconds > 0:
        raise ValueError(f"seconds: {seconds!r} is not allowed; expected > 0 or None")
    radar = EVAL_RADAR if radar is None else radar
    env = PursuitEnv(scenario="chase" if pattern == "chase" else "approach_retreat", perception="classical",
                     navigation=navigation, detector=detector, target={"model": target})
    est = SensorEstimator(navigation, detector, radar, perception, target_rcs=TARGET_RCS_M2.get(target, 0.05))
    env.estimator = est
    shadows = {"camera_only": Perception(est.perception_config.replace(use_radar=False)),
               "radar_only": Perception(est.perception_config.replace(use_camera=False))}
    pipelines = {"fused": est.perception, **shadows}
    options = None
    if pattern != "chase":
        if pattern != "approach_retreat":
            env.behaviour = make_behaviour(pattern, env.config.target.speed)
        options = {"observer_start": OBSERVER_START,
                   "target_start": (START_RANGE_M[pattern], 0.0, TARGET_ALTITUDE, _target_yaw(seed, pattern))}
    steps = int(round((seconds if seconds is not None else DURATION_S[pattern]) * env.config.control_hz))
    rec = EpisodeRecord(pattern, seed, navigation)
    rows: dict[str, list] = {k: [] for k in ("t", "target", "observer", "speed", "raw_t", "raw", "raw_rel",
                                             "raw_target", "raw_observer", "radar", "radar_target")}
    est_rows: dict[str, list] = {v: [] for v in VARIANTS}
    in_view_rows: list[bool] = []
    rel_rows: dict[str, list] = {v: [] for v in VARIANTS}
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
            else:
                est_rows[v].append(te.position)
                rel_rows[v].append(te.position - own[0])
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
    rec.in_view = np.asarray(in_view_rows, dtype=bool)
    rec.raw_t = np.asarray(rows["raw_t"])
    for key in ("raw", "raw_rel", "raw_target", "raw_observer", "radar", "radar_target"):
        setattr(rec, key, np.asarray(rows[key]).reshape(-1, 3))
    return rec


# ---- metrics -----------------------------------------------------------------------------------


def _angles(rel: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.linalg.norm(rel, axis=1)
    return rng, np.arctan2(rel[:, 1], rel[:, 0]), np.arctan2(rel[:, 2], np.hypot(rel[:, 0], rel[:, 1]))


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2 * np.pi) - np.pi


def _rmse(e: np.ndarray) -> float | None:
    e = np.asarray(e, dtype=float)
    return float(np.sqrt(np.mean(e * e))) if e.size else None


def _stats(e: np.ndarray) -> dict[str, float | None]:
    """Published table format: mean error, standard deviation, RMSE."""
    e = np.asarray(e, dtype=float)
    if e.size == 0:
        return {"mean_error": None, "std": None, "rmse": None, "n": 0}
    return {"mean_error": float(e.mean()), "std": float(e.std()), "rmse": _rmse(e), "n": int(e.size)}


@dataclass
class _Errors:
    """Concatenated per-sample errors (range m, azimuth rad, elevation rad, 3D position m)."""

    range: list = field(default_factory=list)
    az: list = field(default_factory=list)
    el: list = field(default_factory=list)
    pos: list = field(default_factory=list)

    def add(self, est_rel: np.ndarray, true_rel: np.ndarray, est_pos: np.ndarray, true_pos: np.ndarray) -> None:
        if len(est_rel) == 0:
            return
        r1, a1, e1 = _angles(est_rel)
        r0, a0, e0 = _angles(true_rel)
        self.range.append(r1 - r0)
        self.az.append(_wrap(a1 - a0))
        self.el.append(e1 - e0)
        self.pos.append(np.linalg.norm(est_pos - true_pos, axis=1))

    def cat(self, name: str) -> np.ndarray:
        parts = getattr(self, name)
        return np.concatenate(parts) if parts else np.zeros(0)

    def summary(self) -> dict[str, Any]:
        return {"range_rmse_m": _rmse(self.cat("range")), "range_mean_error_m": _mean(self.cat("range")),
                "azimuth_rmse_deg": _deg(_rmse(self.cat("az"))), "azimuth_mean_error_deg": _deg(_mean(self.cat("az"))),
                "elevation_rmse_deg": _deg(_rmse(self.cat("el"))),
                "elevation_mean_error_deg": _deg(_mean(self.cat("el"))),
                "position_rmse_m": _rmse(self.cat("pos")), "n": int(self.cat("pos").size)}


def _mean(e: np.ndarray) -> float | None:
    return float(np.mean(e)) if np.size(e) else None


def _deg(x: float | None) -> float | None:
    return None if x is None else math.degrees(x)


def _tracked_mask(rec: EpisodeRecord, variant: str) -> np.ndarray:
    return np.all(np.isfinite(rec.est[variant]), axis=1)


def _hover_stop(rec: EpisodeRecord) -> np.ndarray:
    """Per step: the approach/retreat stop (m) the target hovers at, nan while it flies."""
    d = np.hypot(rec.target[:, 0] - OBSERVER_START[0], rec.target[:, 1] - OBSERVER_START[1])
    stops = np.asarray(ApproachRetreat.STOPS)
    nearest = stops[np.argmin(np.abs(d[:, None] - stops[None, :]), axis=1)]
    holding = (np.abs(d - nearest) < HOLD_TOLERANCE) & (rec.target_speed < HOLD_SPEED)
    return np.where(holding, nearest, np.nan)


def summarize(records: Sequence[EpisodeRecord]) -> dict[str, Any]:
    """Raw / tracked / per-variant metrics over ``records`` (all patterns pooled)."""
    raw, tracked, seen = _Errors(), _Errors(), _Errors()
    variant = {v: _Errors() for v in VARIANTS}
    common = {v: _Errors() for v in VARIANTS}
    radar_raw: list[np.ndarray] = []
    n_steps = n_common = 0
    for rec in records:
        raw.add(rec.raw_rel, rec.raw_target - rec.raw_observer, rec.raw, rec.raw_target)
        if len(rec.radar):
            radar_raw.append(np.linalg.norm(rec.radar - rec.radar_target, axis=1))
        masks = {v: _tracked_mask(rec, v) for v in VARIANTS}
        both = masks["fused"] & masks["camera_only"] & masks["radar_only"]
        n_steps += len(rec.t)
        n_common += int(both.sum())
        for v in VARIANTS:
            m = masks[v]
            variant[v].add(rec.est_rel[v][m], rec.true_rel[m], rec.est[v][m], rec.target[m])
            common[v].add(rec.est_rel[v][both], rec.true_rel[both], rec.est[v][both], rec.target[both])
        iv = masks["fused"] & rec.in_view
        seen.add(rec.est_rel["fused"][iv], rec.true_rel[iv], rec.est["fused"][iv], rec.target[iv])
        tracked = variant["fused"]
    radar_e = np.concatenate(radar_raw) if radar_raw else np.zeros(0)
    return {
        "raw": raw.summary(),
        "tracked": tracked.summary(),
        "tracked_in_view": seen.summary(),
        "variants": {v: variant[v].summary() for v in VARIANTS},
        "variants_on_common_steps": {v: common[v].summary() for v in VARIANTS},
        "raw_radar_position_rmse_m": _rmse(radar_e),
        "track_coverage": {v: (variant[v].cat("pos").size / n_steps if n_steps else 0.0) for v in VARIANTS},
        "common_step_fraction": n_common / n_steps if n_steps else 0.0,
    }


def by_hover_distance(records: Sequence[EpisodeRecord]) -> list[dict[str, Any]]:
    """Per approach/retreat hover distance: range errors in the published table format, angles, 3D."""
    out = []
    recs = [r for r in records if r.pattern == "approach_retreat"]
    for stop in ApproachRetreat.STOPS:
        raw, tracked = _Errors(), _Errors()
        variant = {v: _Errors() for v in VARIANTS}
        for rec in recs:
            label = _hover_stop(rec)
            at = label == stop
            t_hold = rec.t[at]
            if len(rec.raw_t) and len(t_hold):
                raw_at = np.isin(rec.raw_t, t_hold)
                raw.add(rec.raw_rel[raw_at], (rec.raw_target - rec.raw_observer)[raw_at], rec.raw[raw_at],
                        rec.raw_target[raw_at])
            for v in VARIANTS:
                m = at & _tracked_mask(rec, v)
                variant[v].add(rec.est_rel[v][m], rec.true_rel[m], rec.est[v][m], rec.target[m])
        tracked = variant["fused"]
        row = {"distance_m": stop,
               "range_raw": _stats(raw.cat("range")), "range_tracked": _stats(tracked.cat("range")),
               "azimuth_rmse_deg": {"raw": _deg(_rmse(raw.cat("az"))), "tracked": _deg(_rmse(tracked.cat("az")))},
               "elevation_rmse_deg": {"raw": _deg(_rmse(raw.cat("el"))),
                                      "tracked": _deg(_rmse(tracked.cat("el")))},
               "position_rmse_m": {"raw": _rmse(raw.cat("pos")), "tracked": _rmse(tracked.cat("pos")),
                                   "camera_only": _rmse(variant["camera_only"].cat("pos")),
                                   "radar_only": _rmse(variant["radar_only"].cat("pos"))},
               "detections": int(raw.cat("pos").size)}
        out.append(row)
    return out


def _diagnostics(records: Sequence[EpisodeRecord]) -> dict[str, Any]:
    """Per episode: the navigation yaw bias next to the tracked azimuth bias, and the classical range bias."""
    rows = []
    for rec in records:
        m = _tracked_mask(rec, "fused")
        e = _Errors()
        e.add(rec.est_rel["fused"][m], rec.true_rel[m], rec.est["fused"][m], rec.target[m])
        cam = _tracked_mask(rec, "camera_only")
        c = _Errors()
        c.add(rec.est_rel["camera_only"][cam], rec.true_rel[cam], rec.est["camera_only"][cam], rec.target[cam])
        raw_ratio = None
        if len(rec.raw):
            r_est = np.linalg.norm(rec.raw_rel, axis=1)
            r_true = np.linalg.norm(rec.raw_target - rec.raw_observer, axis=1)
            raw_ratio = float(np.median(r_est / r_true) - 1.0)
        rows.append({"pattern": rec.pattern, "seed": rec.seed, "navigation": rec.navigation,
                     "yaw_bias_deg": rec.yaw_bias_deg,
                     "tracked_azimuth_mean_error_deg": _deg(_mean(e.cat("az"))),
                     "tracked_elevation_mean_error_deg": _deg(_mean(e.cat("el"))),
                     "raw_range_median_relative_error": raw_ratio,
                     "camera_only_range_mean_error_m": _mean(c.cat("range")),
                     "steps": rec.steps, "crash": rec.crashed})
    return {"episodes": rows}


def evaluate_tracking(seed: int = 0, episodes: int = 3, navigation: str = "consumer",
                      compare_navigation: Sequence[str] = ("ideal",), patterns: Sequence[str] = PATTERNS,
                      chase_policy: Callable[[np.ndarray], np.ndarray] | None = None, seconds: float | None = None,
                      detector: str = "default", target: str = "phantom", perception: dict[str, Any] | None = None,
                      progress: bool = True) -> tuple[dict[str, Any], dict[str, list[EpisodeRecord]]]:
    """Run every pattern ``episodes`` times per navigation preset; returns (JSON-ready result, records by nav).

    ``chase`` is skipped without ``chase_policy``. The headline keys use ``navigation``.
    """
    from tqdm import tqdm

    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes: {episodes!r} is not allowed; expected an integer >= 1")
    for p in patterns:
        if p not in PATTERNS:
            raise ValueError(f"patterns: {p!r} is not allowed; choose from {list(PATTERNS)}")
    pats = [p for p in patterns if p != "chase" or chase_policy is not None]
    navs = [navigation, *[n for n in compare_navigation if n != navigation]]
    jobs = [(n, p, e) for n in navs for p in pats for e in range(episodes)]
    records: dict[str, list[EpisodeRecord]] = {n: [] for n in navs}
    bar = tqdm(jobs, desc="evaluate tracking", unit="episode", disable=not progress)
    for nav, pattern, e in bar:
        bar.set_postfix_str(f"{nav} {pattern} #{e}")
        records[nav].append(run_episode(pattern, seed + 1000 * e + PATTERNS.index(pattern), nav,
                                        policy=chase_policy if pattern == "chase" else None, seconds=seconds,
                                        detector=detector, target=target, perception=perception))
    main = records[navigation]
    s = summarize(main)
    common = s["variants_on_common_steps"]
    result: dict[str, Any] = {
        "distance_model": "classical",
        "distance_note": "focal-length range from the box width with an assumed 0.5 m target width "
                         "(perception/distance/classical.py); the learned regressor does not exist yet",
        "navigation": navigation,
        "detector": detector,
        "target": target,
        "radar": EVAL_RADAR,
        "perception_overrides": perception or {},
        "patterns": pats,
        "episodes_per_pattern": episodes,
        "seed": seed,
        "azimuth_rmse_deg": s["tracked"]["azimuth_rmse_deg"],
        "elevation_rmse_deg": s["tracked"]["elevation_rmse_deg"],
        "raw_azimuth_rmse_deg": s["raw"]["azimuth_rmse_deg"],
        "raw_elevation_rmse_deg": s["raw"]["elevation_rmse_deg"],
        "range_rmse_m": {"raw": s["raw"]["range_rmse_m"], "tracked": s["tracked"]["range_rmse_m"]},
        "position_rmse_m": {"raw": s["raw"]["position_rmse_m"], "tracked": s["tracked"]["position_rmse_m"],
                            "camera_only": common["camera_only"]["position_rmse_m"],
                            "radar_only": common["radar_only"]["position_rmse_m"],
                            "fused": common["fused"]["position_rmse_m"],
                            "raw_radar": s["raw_radar_position_rmse_m"],
                            "note": "raw: camera measurements one by one; tracked: the default (fused) track "
                                    "over all its steps; camera_only/radar_only/fused: the three pipelines on "
                                    "the steps where all three have a confirmed track"},
        "by_hover_distance": by_hover_distance(main),
        "by_pattern": {p: summarize([r for r in main if r.pattern == p]) for p in pats},
        "by_navigation": {},
        "summary": s,
        "diagnostics": _diagnostics([r for n in navs for r in records[n]]),
    }
    for nav in navs:
        sn = summarize(records[nav])
        hover = summarize([r for r in records[nav] if r.pattern in HOVER_PATTERNS])
        result["by_navigation"][nav] = {
            "azimuth_rmse_deg": sn["tracked"]["azimuth_rmse_deg"],
            "elevation_rmse_deg": sn["tracked"]["elevation_rmse_deg"],
            "raw_azimuth_rmse_deg": sn["raw"]["azimuth_rmse_deg"],
            "raw_elevation_rmse_deg": sn["raw"]["elevation_rmse_deg"],
            "hover_azimuth_rmse_deg": hover["tracked"]["azimuth_rmse_deg"],
            "hover_elevation_rmse_deg": hover["tracked"]["elevation_rmse_deg"],
            "in_view_azimuth_rmse_deg": sn["tracked_in_view"]["azimuth_rmse_deg"],
            "in_view_elevation_rmse_deg": sn["tracked_in_view"]["elevation_rmse_deg"],
            "in_view_step_fraction": (sn["tracked_in_view"]["n"] / sn["tracked"]["n"]) if sn["tracked"]["n"] else 0.0,
            "angles_by_hover_distance": [
                {"distance_m": r["distance_m"], "azimuth_rmse_deg": r["azimuth_rmse_deg"],
                 "elevation_rmse_deg": r["elevation_rmse_deg"]} for r in by_hover_distance(records[nav])],
            "range_rmse_m": {"raw": sn["raw"]["range_rmse_m"], "tracked": sn["tracked"]["range_rmse_m"]},
            "position_rmse_m": {"raw": sn["raw"]["position_rmse_m"], "tracked": sn["tracked"]["position_rmse_m"]},
        }
    steps = sum(r.steps for n in navs for r in records[n])
    wall = sum(r.wall_s for n in navs for r in records[n])
    result["env_steps_per_s"] = steps / wall if wall > 0 else None
    result["targets"] = _targets(result)
    return result, records


def _targets(result: dict[str, Any]) -> dict[str, Any]:
    """The issue's targets, each with the measured value and whether it is met."""
    def check(value: float | None, limit: float) -> dict[str, Any]:
        return {"value": value, "limit": limit, "met": value is not None and value <= limit}

    pos = result["position_rmse_m"]
    out = {
        "tracked_azimuth_rmse_deg <= 1.0 (main navigation)": check(result["azimuth_rmse_deg"], 1.0),
        "tracked_elevation_rmse_deg <= 0.5 (main navigation)": check(result["elevation_rmse_deg"], 0.5),
    }
    ideal = result["by_navigation"].get("ideal")
    if ideal is not None:
        out["ideal: tracked_azimuth_rmse_deg <= 0.05"] = check(ideal["azimuth_rmse_deg"], 0.05)
        out["ideal: tracked_elevation_rmse_deg <= 0.05"] = check(ideal["elevation_rmse_deg"], 0.05)
    if pos["raw"] is not None and pos["tracked"] is not None:
        out["tracked_position_rmse <= raw/2"] = check(pos["tracked"], 0.5 * pos["raw"])
    if None not in (pos["fused"], pos["camera_only"], pos["radar_only"]):
        out["fused < camera_only and fused < radar_only"] = {
            "value": pos["fused"], "limit": min(pos["camera_only"], pos["radar_only"]),
            "met": pos["fused"] < min(pos["camera_only"], pos["radar_only"])}
    return out


# ---- figures -----------------------------------------------------------------------------------


def write_figures(result: dict[str, Any], records: Sequence[EpisodeRecord], out: Path) -> list[str]:
    """``tracking_time_series.png``, ``error_vs_distance.png``, ``camera_radar_fused.png`` into ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    files = []
    rec = next((r for r in records if r.pattern == "approach_retreat"), records[0] if records else None)
    if rec is not None:
        fig, axes = plt.subplots(3, 1, figsize=(11, 8.5), sharex=True, constrained_layout=True)
        r0, a0, e0 = _angles(rec.true_rel)
        labels = (("range (m)", 0, 1.0), ("azimuth (deg)", 1, math.degrees(1)), ("elevation (deg)", 2, math.degrees(1)))
        for ax, (label, i, k) in zip(axes, labels, strict=True):
            ax.plot(rec.t, (r0, a0, e0)[i] * k, color="k", lw=1.4, label="true")
            if len(rec.raw):
                ax.plot(rec.raw_t, _angles(rec.raw_rel)[i] * k, ".", color="tab:orange", ms=2, alpha=0.5,
                        label="raw camera")
            for v, color in (("fused", "tab:blue"), ("radar_only", "tab:green"), ("camera_only", "tab:red")):
                rel = rec.est_rel[v]
                ok = np.all(np.isfinite(rel), axis=1)
                vals = np.full(len(rel), np.nan)
                if ok.any():
                    vals[ok] = _angles(rel[ok])[i] * k
                ax.plot(rec.t, vals, color=color, lw=1.0 if v == "fused" else 0.7,
                        alpha=1.0 if v == "fused" else 0.7, label=f"tracked ({v.replace('_', ' ')})")
            ax.set_ylabel(label)
            ax.grid(alpha=0.3)
        axes[0].legend(fontsize=8, ncol=5, loc="upper left")
        axes[-1].set_xlabel("time (s)")
        axes[0].set_title(f"{rec.pattern}, {rec.navigation} navigation, seed {rec.seed}: estimated vs true "
                          "(world frame, as seen from the observer)")
        fig.savefig(out / "tracking_time_series.png", dpi=110)
        plt.close(fig)
        files.append("tracking_time_series.png")

    rows = [r for r in result["by_hover_distance"] if r["range_raw"]["n"]]
    if rows:
        d = [r["distance_m"] for r in rows]
        fig, axes = plt.subplots(1, 3, figsize=(14, 4.2), constrained_layout=True)
        for key, name, color in (("range_raw", "raw", "tab:orange"), ("range_tracked", "tracked", "tab:blue")):
            axes[0].errorbar(d, [r[key]["mean_error"] for r in rows], yerr=[r[key]["std"] or 0 for r in rows],
                             fmt="o-", color=color, capsize=3, label=f"{name}: mean ± std")
            axes[0].plot(d, [r[key]["rmse"] for r in rows], "s--", color=color, label=f"{name}: RMSE")
        axes[0].axhline(0, color="k", lw=0.6)
        axes[0].set_xlabel("hover distance (m)")
        axes[0].set_ylabel("range error (m)")
        axes[0].legend(fontsize=8)
        for ax, key in ((axes[1], "azimuth_rmse_deg"), (axes[2], "elevation_rmse_deg")):
            for kind, color in (("raw", "tab:orange"), ("tracked", "tab:blue")):
                ax.plot(d, [r[key][kind] for r in rows], "o-", color=color, label=kind)
            ax.set_xlabel("hover distance (m)")
            ax.set_ylabel(key.replace("_rmse_deg", " RMSE (deg)"))
            ax.legend(fontsize=8)
        for ax in axes:
            ax.grid(alpha=0.3)
        fig.suptitle(f"error vs distance (approach/retreat hovers, {result['navigation']} navigation, "
                     f"classical range)")
        fig.savefig(out / "error_vs_distance.png", dpi=110)
        plt.close(fig)
        files.append("error_vs_distance.png")

    fig, axes = plt.subplots(1, 2, figsize=(14, 4.5), constrained_layout=True)
    pats = list(result["by_pattern"])
    width = 0.25
    for j, (v, color) in enumerate((("camera_only", "tab:red"), ("radar_only", "tab:green"), ("fused", "tab:blue"))):
        vals = [result["by_pattern"][p]["variants_on_common_steps"][v]["position_rmse_m"] or 0.0 for p in pats]
        axes[0].bar(np.arange(len(pats)) + (j - 1) * width, vals, width, color=color, label=v.replace("_", " "))
    axes[0].set_xticks(np.arange(len(pats)), pats, rotation=15)
    axes[0].set_ylabel("3D position RMSE (m)")
    axes[0].legend(fontsize=8)
    axes[0].grid(alpha=0.3, axis="y")
    if rec is not None:
        for v, color in (("camera_only", "tab:red"), ("radar_only", "tab:green"), ("fused", "tab:blue")):
            err = np.linalg.norm(rec.est[v] - rec.target, axis=1)
            axes[1].plot(rec.t, err, color=color, lw=0.9, label=v.replace("_", " "))
        if len(rec.raw):
            axes[1].plot(rec.raw_t, np.linalg.norm(rec.raw - rec.raw_target, axis=1), ".", color="tab:orange",
                         ms=1.5, alpha=0.4, label="raw camera")
        axes[1].set_yscale("log")
        axes[1].set_xlabel("time (s)")
        axes[1].set_ylabel("3D position error (m)")
        axes[1].set_title(f"{rec.pattern}, seed {rec.seed}")
        axes[1].legend(fontsize=8)
        axes[1].grid(alpha=0.3)
    fig.suptitle("camera only vs radar only vs fused")
    fig.savefig(out / "camera_radar_fused.png", dpi=110)
    plt.close(fig)
    files.append("camera_radar_fused.png")
    return files
