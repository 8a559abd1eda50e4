"""Closed-loop evaluation of chase policies: the same scenarios and seeds for every policy.

Each policy flies ``episodes`` episodes of each scenario; episode ``i`` of a scenario is reset
with ``seed + i`` for every policy, so the policies meet the same starts, targets, weather and
sensor noise (a paired comparison). Figures per episode come from
:meth:`cuav_env.recording.EpisodeLog.metrics`; the summary gives each figure's mean, standard
deviation and a 90 % interval of the mean (bootstrap over episodes).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
from tqdm import tqdm

from cuav_env.config import EnvConfig, load_env_config
from cuav_env.envs.pursuit import PursuitEnv
from cuav_env.recording import EpisodeLog
from cuav_env.scenarios.presets import SCENARIOS
from perception.bootstrap import sequence_interval
from perception.validation import ConfigError, check_number
from policies import EVAL_SEED

Policy = Callable[[np.ndarray], np.ndarray]
"""Anything that maps the env's vector observation to an action in [-1, 1]^4."""

SUMMARY_FIGURES = ("in_view_fraction", "in_standoff_fraction", "track_fraction", "reward_per_step",
                   "position_rmse_m", "range_rmse_m", "cue_rmse_m", "position_nees_median", "nees_within_95_fraction",
                   "centring_error_px", "time_to_first_view_s",
                   "time_to_track_s", "time_to_camera_lock_s", "time_to_standoff_s",
                   "payload_right_fraction", "payload_decision_s", "payload_decision_right",
                   "other_target_fraction", "wrong_track_fraction", "crashed")
"""The per-episode figures the summary aggregates (``crashed`` is 0/1, so its mean is the crash rate;
the fractions and the reward per step are over the planned episode length, a crash's lost time included;
the payload figures are :meth:`~cuav_env.recording.EpisodeLog.metrics`', over the tracked steps; ``cue_rmse_m``
is the belief's 3D error over the tracked steps before the camera's first lock (the cue the observer flies to, and
the few steps of detections the lock takes; the oracle scores 0); ``position_nees_median`` and
``nees_within_95_fraction`` are how honest the belief's covariance is over the tracked steps (the median of
eᵀ P⁻¹ e and its fraction below χ²(3)'s 95th percentile; consistent: 2.37 and 0.95; None for the oracle); the
times to a track, to the camera's lock and to the band are from the first step, None where never reached, so their
summary is over the episodes that reached them: read ``n`` beside the mean; ``other_target_fraction`` and
``wrong_track_fraction`` are the tracked steps whose track followed another intruder / anything but the target,
sensor modes)."""


def episode_figures(log: EpisodeLog, config: EnvConfig, planned_steps: int | None = None) -> dict[str, Any]:
    """One episode's closed-loop figures (:meth:`EpisodeLog.metrics` plus the flat ones summarised).

    With ``planned_steps``, the fractions and the reward per step are over the planned episode:
    the time after a crash counts as out of view, out of the band, untracked and unrewarded, so an
    early crash cannot score well on the steps flown before it."""
    k = config.camera
    metrics = log.metrics(config.reward.standoff, (k.width, k.height))
    pos = metrics.get("position_error_m") or {}
    planned = max(metrics["steps"], planned_steps or 0)
    flown = metrics["steps"] / planned
    for name in ("in_view_fraction", "in_standoff_fraction", "track_fraction"):
        metrics[name] *= flown
    metrics.update({
        "planned_steps": planned,
        "reward_per_step": metrics["total_reward"] / planned,
        "position_rmse_m": pos.get("rmse", math.nan),
        "range_rmse_m": (metrics.get("range_error_m") or {}).get("rmse", math.nan),
        "cue_rmse_m": (metrics.get("cue_position_error_m") or {}).get("rmse"),  # None: never a belief
        "centring_error_px": metrics["centring_error_px"]["mean"],  # None when never in view
        "crashed": float(metrics["crash"] is not None),
        "position_nees_median": (metrics.get("position_nees") or {}).get("median"),  # None: no covariance
        "nees_within_95_fraction": (metrics.get("position_nees") or {}).get("within_95"),
    })
    return metrics


def designation_error_m(estimator: Any, target_position: Any) -> float | None:
    """How far (m) the estimator's designation of the target (drawn at reset) is from the target's position then,
    where it was drawn with an error (``EnvConfig.designation_std``); None otherwise."""
    designation = getattr(estimator, "designation", None)
    if designation is None or not any(getattr(estimator, "designation_std", (0.0, 0.0))):
        return None
    return float(np.linalg.norm(designation[0] - np.asarray(target_position, dtype=float)))


def run_episode(env: PursuitEnv, policy: Policy, seed: int, steps: int) -> dict[str, Any]:
    """Fly ``policy`` for up to ``steps`` control steps from ``env.reset(seed=seed)`` (and the policy's own
    ``reset()``, when it has one); stop at a crash
    or a lost-timeout termination. Returns :func:`episode_figures` over the ``steps`` planned, plus the
    seed and the start range (the same for every policy on that seed)."""
    obs, info = env.reset(seed=seed)
    if callable(getattr(policy, "reset", None)):  # a policy with memory starts the episode fresh
        policy.reset()
    start_range = float(info["truth"]["distance"])
    off = designation_error_m(env.estimator, env.truth.target.position)
    log = EpisodeLog()
    lost = False
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        log.add(info, reward)
        if terminated or truncated:
            lost = bool(info.get("lost"))
            break
    figures = episode_figures(log, env.config, planned_steps=steps)
    figures.update({"seed": seed, "start_range_m": start_range, "lost_timeout": lost})
    if off is not None:
        figures["designation_error_m"] = off
    return figures


def _interval(values: np.ndarray, seed: int) -> list[float] | None:
    """90 % bootstrap interval of the mean, each episode resampled whole (None below three episodes)."""
    if len(values) < 3:
        return None
    return sequence_interval([{"sequence": i} for i in range(len(values))], values, np.ones(len(values), bool),
                             seed=seed)


def summarise(episodes: Sequence[Mapping[str, Any]], seed: int = 0) -> dict[str, Any]:
    """Mean, std, min, max and a 90 % interval of the mean of each of :data:`SUMMARY_FIGURES`
    over the episodes where it is defined (``n`` says how many; a figure an episode lacks is undefined)."""
    out: dict[str, Any] = {"episodes": len(episodes)}
    for name in SUMMARY_FIGURES:
        v = np.array([math.nan if e.get(name) is None else float(e[name]) for e in episodes], dtype=float)
        v = v[np.isfinite(v)]
        if len(v) == 0:
            out[name] = {"n": 0, "mean": None, "std": None, "min": None, "max": None, "ci90": None}
            continue
        out[name] = {"n": int(len(v)), "mean": float(v.mean()), "std": float(v.std()), "min": float(v.min()),
                     "max": float(v.max()), "ci90": _interval(v, seed)}
    return out


def check_policy(field: str, policy: Any) -> None:
    """``policy`` maps the vector observation to an action (ConfigError naming ``field`` otherwise)."""
    if not callable(policy):
        raise ConfigError(field, f"{policy!r} is not callable; a policy maps an observation to an action")
    trained_on = (getattr(policy, "env_options", None) or {}).get("obs_mode", "vector")
    if trained_on != "vector":
        raise ConfigError(field, f"was trained on obs_mode {trained_on!r}; the evaluation flies policies from the "
                          "'vector' observation")


def check_run(scenarios: Sequence[str], episodes: int, seed: int, seconds: float) -> tuple[str, ...]:
    """The evaluation's scenarios, episodes, first seed and episode length checked; the scenarios as a tuple."""
    check_number("episodes", episodes, ge=1, integer=True)
    check_number("seed", seed, ge=0, integer=True)
    check_number("seconds", seconds, gt=0.0, le=3600.0)
    scenarios = tuple(scenarios)
    if not scenarios:
        raise ConfigError("scenarios", "() is not allowed; give at least one scenario")
    for s in scenarios:
        if s not in SCENARIOS:
            raise ConfigError("scenarios", f"{s!r} is not allowed; choose from {sorted(SCENARIOS)}")
    return scenarios


def evaluate_policies(policies: Mapping[str, Policy], env_options: Mapping[str, Any] | None = None,
                      scenarios: Sequence[str] = ("chase", "evasive", "hover"), episodes: int = 5,
                      seed: int = EVAL_SEED,
                      seconds: float = 30.0, progress: bool = True) -> dict[str, Any]:
    """Fly every policy on every scenario for ``episodes`` seeded episodes of ``seconds``.

    ``env_options`` are :class:`~cuav_env.config.EnvConfig` fields (``scenario`` is set per
    scenario). Returns ``{"config", "by_policy": {name: {"overall", "by_scenario": {scenario:
    summary}}}, "episodes": [...], "wall_s"}``; ``overall`` pools every scenario's episodes.
    """
    if not policies:
        raise ConfigError("policies", "{} is not allowed; give at least one policy")
    for name, policy in policies.items():
        check_policy(f"policies.{name}", policy)
    scenarios = check_run(scenarios, episodes, seed, seconds)
    options = dict(env_options or {})
    if "scenario" in options:
        raise ConfigError("env_options.scenario", "is set per scenario; pass scenarios=... instead")
    base = load_env_config(options)  # a bad option fails here, before any episode
    if base.obs_mode != "vector":
        raise ConfigError("obs_mode", f"{base.obs_mode!r} is not allowed here; the evaluation flies policies "
                          "from the 'vector' observation")
    if base.target.flight_plan is not None and len(scenarios) > 1:
        raise ConfigError("scenarios", f"{list(scenarios)} is not allowed with target.flight_plan: the plan replaces "
                          "every scenario's behaviour and start, so give one scenario")
    steps = base.steps_in(seconds)
    records: list[dict[str, Any]] = []
    t0 = time.perf_counter()
    bar = tqdm(total=len(policies) * len(scenarios) * episodes, desc="policy evaluation", unit="episode",
               disable=not progress)
    for scenario in scenarios:
        env = PursuitEnv(base.replace(scenario=scenario))
        try:
            for name, policy in policies.items():
                for i in range(episodes):
                    rec = run_episode(env, policy, seed + i, steps)
                    records.append({"policy": name, "scenario": scenario, **_flat(rec)})
                    bar.update(1)
        finally:
            env.close()
    bar.close()
    by_policy: dict[str, Any] = {}
    for name in policies:
        mine = [r for r in records if r["policy"] == name]
        by_policy[name] = {"overall": summarise(mine, seed),
                           "by_scenario": {s: summarise([r for r in mine if r["scenario"] == s], seed)
                                           for s in scenarios}}
    return {"config": {"env_options": options, "scenarios": list(scenarios), "episodes": episodes, "seed": seed,
                       "seconds": seconds, "steps_per_episode": steps, "policies": list(policies)},
            "by_policy": by_policy, "episodes": records, "wall_s": time.perf_counter() - t0}


def _flat(rec: Mapping[str, Any]) -> dict[str, Any]:
    """An episode record with JSON-friendly values (NaN -> None)."""
    out: dict[str, Any] = {}
    for k, v in rec.items():
        out[k] = None if isinstance(v, float) and not math.isfinite(v) else v
    return out


def print_summary(result: Mapping[str, Any]) -> None:
    """The summary table as text: one row per policy and scenario."""
    cfg = result["config"]
    print(f"policy evaluation: {cfg['episodes']} episode(s) x {len(cfg['scenarios'])} scenario(s), "
          f"{cfg['seconds']:g} s each, seeds {cfg['seed']}..{cfg['seed'] + cfg['episodes'] - 1}")
    print(f"  {'policy':24s} {'scenario':16s} {'in view':>8s} {'in band':>8s} {'track':>6s} {'reward/step':>11s} "
          f"{'3D RMSE m':>9s} {'cue RMSE m':>10s} {'NEES p50':>8s} {'in χ²95':>7s} "
          f"{'payload ok':>10s} {'to band s':>9s} {'on other':>8s} "
          f"{'crashes':>7s}")

    def fmt(s: Mapping[str, Any], name: str, spec: str) -> str:
        return "n/a" if s[name]["mean"] is None else format(s[name]["mean"], spec)

    for name, res in result["by_policy"].items():
        for scenario, s in [*res["by_scenario"].items(), ("all", res["overall"])]:
            print(f"  {name:24s} {scenario:16s} {fmt(s, 'in_view_fraction', '.3f'):>8s} "
                  f"{fmt(s, 'in_standoff_fraction', '.3f'):>8s} {fmt(s, 'track_fraction', '.3f'):>6s} "
                  f"{fmt(s, 'reward_per_step', '.3f'):>11s} {fmt(s, 'position_rmse_m', '.2f'):>9s} "
                  f"{fmt(s, 'cue_rmse_m', '.2f'):>10s} {fmt(s, 'position_nees_median', '.2f'):>8s} "
                  f"{fmt(s, 'nees_within_95_fraction', '.3f'):>7s} "
                  f"{fmt(s, 'payload_right_fraction', '.3f'):>10s} {fmt(s, 'time_to_standoff_s', '.1f'):>9s} "
                  f"{fmt(s, 'other_target_fraction', '.3f'):>8s} "
                  f"{int(round(s['crashed']['mean'] * s['episodes'])):>7d}")
