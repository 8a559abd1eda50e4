"""Is the belief's covariance honest? Where is it not, and why? Seeded closed-loop episodes scored by NEES.

    python scripts/covariance_check.py --out runs/nees_v1/check_consumer --episodes 10 --seconds 40 \\
        --scenarios chase evasive radar_cue --navigation consumer --seed 1000

Every episode flies the scripted pure pursuit under ``--perception`` (default surrogate); episode ``i``
of a scenario is reset with ``seed + i``, as in ``cuav evaluate policy``. On every tracked step it takes
the error e of the world belief and e_own of the observer's own-position estimate, and scores them
against four covariances (NEES eᵀP⁻¹e; consistent: median 2.37, 95 % of the steps below 7.81):

* ``world``: the world error in the covariance the env reports (the track's plus the own-position error,
  :attr:`perception.pipeline.TargetEstimate.world_covariance`);
* ``track_only``: the world error in the track filter's covariance alone (what was reported before);
* ``relative``: e - e_own, the position relative to the own estimate, in the track filter's covariance;
* ``own_filter`` / ``own_actual``: e_own in the own filter's covariance, and in the covariance of its
  actual error (the filter's plus the GNSS bias it cannot see).

Writes ``covariance_check.json`` (pooled and per scenario: median, mean and fraction below the 95 %
bound of each) and ``covariance_check.png`` (the NEES distributions against χ²(3)).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from scipy.stats import chi2  # noqa: E402
from tqdm import tqdm  # noqa: E402

from cuav_env.config import load_env_config  # noqa: E402
from cuav_env.envs.pursuit import PursuitEnv  # noqa: E402
from cuav_env.recording import CHI2_3_95, nees_summary  # noqa: E402
from policies import EVAL_SEED, make_policy  # noqa: E402
from policies.evaluate import check_run  # noqa: E402
from policies.scripted import standoff_for  # noqa: E402

SCORES = ("world", "track_only", "relative", "own_filter", "own_actual")


def _nees(e: np.ndarray, P: np.ndarray) -> float:
    return float(e @ np.linalg.solve(P, e))


def episode_scores(env: PursuitEnv, seed: int, steps: int) -> dict[str, list[float]]:
    """Every tracked step's NEES under each of :data:`SCORES` for one seeded pure-pursuit episode."""
    policy = make_policy("pure_pursuit", standoff=standoff_for(env.config.reward.standoff),
                         control_hz=env.config.control_hz)
    obs, _ = env.reset(seed=seed)
    per = env.estimator.perception
    out: dict[str, list[float]] = {k: [] for k in SCORES}
    for _ in range(steps):
        obs, _, terminated, truncated, info = env.step(policy(obs))
        est = info["estimate"]
        if est.get("has_track") and est.get("covariance") is not None:
            t = float(est["t"])
            own = per.own_state(t)
            own_actual = per.own_error_cov(t)  # read only: no state is changed
            world = np.asarray(est["covariance"])[:3, :3]
            reported = per.estimate(t)  # the env's own call of this step again: the same track, nothing changes
            track = reported.covariance[:3, :3]
            e = np.asarray(est["position"]) - np.asarray(info["truth"]["target_position"])
            e_own = own[0] - np.asarray(info["truth"]["observer_position"])
            out["world"].append(_nees(e, world))
            out["track_only"].append(_nees(e, track))
            out["relative"].append(_nees(e - e_own, track))
            out["own_filter"].append(_nees(e_own, own[2]))
            out["own_actual"].append(_nees(e_own, own_actual))
        if terminated or truncated:
            break
    return out


def summary(values: list[float]) -> dict[str, Any]:
    """Median, mean and the fraction below χ²(3)'s 95th percentile of NEES values (None when empty)."""
    return nees_summary(np.asarray(values, dtype=float)) or {"median": None, "mean": None, "within_95": None,
                                                              "steps": 0}


def run(scenarios: list[str], episodes: int, seconds: float, seed: int, navigation: str, perception: str,
        progress: bool = True, range_error: str = "white") -> tuple[dict[str, Any], dict[str, dict[str, list[float]]]]:
    """Fly every scenario's seeded episodes; returns (the summary, the pooled NEES values per scenario)."""
    scenarios = list(check_run(scenarios, episodes, seed, seconds))
    if perception == "oracle":
        raise ValueError("perception: 'oracle' is not allowed; the oracle's belief is the truth and has no covariance")
    t0 = time.perf_counter()
    values: dict[str, dict[str, list[float]]] = {}
    bar = tqdm(total=len(scenarios) * episodes, desc="covariance check", unit="episode", disable=not progress)
    for scenario in scenarios:
        config = load_env_config({"perception": perception, "navigation": navigation, "scenario": scenario,
                                  "range_error": range_error})
        env = PursuitEnv(config)
        pooled: dict[str, list[float]] = {k: [] for k in SCORES}
        try:
            for i in range(episodes):
                for k, v in episode_scores(env, seed + i, config.steps_in(seconds)).items():
                    pooled[k].extend(v)
                bar.update(1)
        finally:
            env.close()
        values[scenario] = pooled
    bar.close()
    everything = {k: [x for s in scenarios for x in values[s][k]] for k in SCORES}
    result = {"config": {"scenarios": scenarios, "episodes": episodes, "seconds": seconds, "seed": seed,
                         "navigation": navigation, "perception": perception, "range_error": range_error,
                         "policy": "pure_pursuit"},
              "consistent": {"median": float(chi2.median(3)), "mean": 3.0, "within_95": 0.95},
              "overall": {k: summary(everything[k]) for k in SCORES},
              "by_scenario": {s: {k: summary(values[s][k]) for k in SCORES} for s in scenarios},
              "wall_s": time.perf_counter() - t0}
    return result, values


def plot(values: dict[str, dict[str, list[float]]], path: Path, title: str) -> None:
    """One panel per scenario: the NEES distributions (CDF) of each score against χ²(3)."""
    fig, axes = plt.subplots(1, len(values), figsize=(5 * len(values), 4), squeeze=False, sharey=True)
    grid = np.logspace(-2, 2.5, 300)
    for ax, (scenario, scores) in zip(axes[0], values.items(), strict=True):
        ax.plot(grid, chi2.cdf(grid, 3), "k--", lw=2, label="χ²(3): consistent")
        for name in SCORES:
            v = np.sort(np.asarray(scores[name]))
            if v.size:
                ax.plot(v, np.arange(1, v.size + 1) / v.size, label=name)
        ax.axvline(CHI2_3_95, color="grey", lw=0.8)
        ax.set_xscale("log")
        ax.set_xlabel("NEES  eᵀP⁻¹e")
        ax.set_title(scenario)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("fraction of tracked steps")
    axes[0][-1].legend(fontsize=8, loc="lower right")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, required=True, help="folder for covariance_check.json and .png")
    ap.add_argument("--scenarios", nargs="+", default=["chase", "evasive", "radar_cue"])
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--seconds", type=float, default=40.0)
    ap.add_argument("--seed", type=int, default=EVAL_SEED)
    ap.add_argument("--navigation", default="consumer", help="ideal, rtk or consumer (default)")
    ap.add_argument("--perception", default="surrogate", help="surrogate (default), learned or classical")
    ap.add_argument("--range-error", default="white", help="white (default) or correlated: EnvConfig.range_error")
    args = ap.parse_args(argv)
    try:
        result, values = run(args.scenarios, args.episodes, args.seconds, args.seed, args.navigation,
                             args.perception, range_error=args.range_error)
    except ValueError as err:  # ConfigError is one: it names the field, the value and what is allowed
        print(f"covariance_check: {err}", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "covariance_check.json").write_text(json.dumps(result, indent=2))
    plot(values, args.out / "covariance_check.png",
         f"NEES, {args.perception} perception ({args.range_error} range error), {args.navigation} navigation, "
         f"seeds {args.seed}.."
         f"{args.seed + args.episodes - 1}, pure pursuit")
    print(f"{'score':12s} {'median':>7s} {'mean':>7s} {'in χ²95':>7s}   (consistent: 2.37, 3.00, 0.950)")
    for name, s in result["overall"].items():
        if s["steps"]:
            print(f"{name:12s} {s['median']:7.2f} {s['mean']:7.2f} {s['within_95']:7.3f}")
    print(f"{sum(s['steps'] for s in [result['overall']['world']])} tracked steps, {result['wall_s']:.0f} s; wrote "
          f"{args.out / 'covariance_check.json'}, {args.out / 'covariance_check.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
