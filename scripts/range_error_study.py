"""How should the tracker book the learned range's error? Seeded closed-loop episodes, four bookings.

    python scripts/range_error_study.py --out runs/range_bias_v1/study --episodes 10 --seconds 40 \\
        --scenarios chase evasive radar_cue --seed 1000

The learned range's error persists over frames for one target (the shipped error model's fit: 47 % of its
variance, with a 1.37 s time constant). Every episode flies the scripted pure pursuit under surrogate
perception, episode ``i`` of a scenario reset with ``seed + i`` as in ``cuav evaluate policy``, once
per booking (:data:`VARIANTS`):

* ``white``: every frame's range error fresh (the default), with the camera range σ of a
  radar-supported track raised by ``radar_range_priority`` (3), the fixed factor that keeps a shared
  bias from out-voting the radar;
* ``white_priority_1``: the same without that factor;
* ``correlated``: the persisting share as a consider state per track, the factor kept (what
  ``range_error: correlated`` runs);
* ``correlated_priority_1``: the consider state without the factor.

Writes ``range_error_study.json`` (per booking and scenario: the mean 3D RMSE, NEES median, fraction of
steps inside χ²(3)'s 95 % bound, in-band fraction and cue RMSE, with 90 % intervals over episodes, from
:func:`policies.evaluate.summarise`) and ``range_error_study.png``.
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
from tqdm import tqdm  # noqa: E402

from cuav_env.config import load_env_config  # noqa: E402
from cuav_env.envs.pursuit import PursuitEnv  # noqa: E402
from perception.pipeline import Perception  # noqa: E402
from policies import make_policy  # noqa: E402
from policies.evaluate import check_run, run_episode, summarise  # noqa: E402
from policies.scripted import standoff_for  # noqa: E402

VARIANTS: dict[str, tuple[str, dict[str, Any]]] = {
    "white": ("white", {}),
    "white_priority_1": ("white", {"radar_range_priority": 1.0}),
    "correlated": ("correlated", {}),
    "correlated_priority_1": ("correlated", {"radar_range_priority": 1.0}),
}
"""Booking name -> (the env's ``range_error``, PerceptionConfig fields changed on top of it)."""
FIGURES = ("position_rmse_m", "position_nees_median", "nees_within_95_fraction", "in_standoff_fraction",
           "cue_rmse_m")


def make_env(scenario: str, variant: str, navigation: str = "consumer") -> PursuitEnv:
    """A surrogate-perception env of ``scenario`` whose pipeline books the range error as ``variant`` says."""
    if variant not in VARIANTS:
        raise ValueError(f"variant: {variant!r} is not allowed; choose from {list(VARIANTS)}")
    range_error, changes = VARIANTS[variant]
    env = PursuitEnv(load_env_config({"perception": "surrogate", "navigation": navigation, "scenario": scenario,
                                      "range_error": range_error}))
    if changes:  # the same pipeline with those fields changed, its models kept
        est = env.estimator
        est.perception_config = est.perception_config.replace(**changes)
        est.perception = Perception(est.perception_config, distance=est.perception.distance,
                                    payload=est.perception.payload)
    return env


def run(variants: list[str], scenarios: list[str], episodes: int, seconds: float, seed: int,
        navigation: str = "consumer", progress: bool = True) -> dict[str, Any]:
    """Fly every (booking, scenario) pair's seeded episodes; returns the JSON-ready summary."""
    scenarios = list(check_run(scenarios, episodes, seed, seconds))
    for v in variants:
        if v not in VARIANTS:
            raise ValueError(f"variants: {v!r} is not allowed; choose from {list(VARIANTS)}")
    t0 = time.perf_counter()
    out: dict[str, Any] = {}
    bar = tqdm(total=len(variants) * len(scenarios) * episodes, desc="range error study", unit="episode",
               disable=not progress)
    for variant in variants:
        out[variant] = {}
        pooled: list[dict[str, Any]] = []
        for scenario in scenarios:
            env = make_env(scenario, variant, navigation)
            policy = make_policy("pure_pursuit", standoff=standoff_for(env.config.reward.standoff),
                                 control_hz=env.config.control_hz)
            try:
                eps = []
                for i in range(episodes):
                    eps.append(run_episode(env, policy, seed + i, env.config.steps_in(seconds)))
                    bar.update(1)
            finally:
                env.close()
            pooled.extend(eps)
            s = summarise(eps, seed)
            out[variant][scenario] = {k: s[k] for k in FIGURES}
        s = summarise(pooled, seed)
        out[variant]["all"] = {k: s[k] for k in FIGURES}
    bar.close()
    return {"config": {"variants": variants, "scenarios": scenarios, "episodes": episodes, "seconds": seconds,
                       "seed": seed, "navigation": navigation, "perception": "surrogate", "policy": "pure_pursuit",
                       "bookings": {v: {"range_error": VARIANTS[v][0], **VARIANTS[v][1]} for v in variants}},
            "results": out, "wall_s": time.perf_counter() - t0}


def plot(result: dict[str, Any], path: Path) -> None:
    """3D RMSE and the fraction of steps inside the NEES bound, per scenario, one bar per booking."""
    res, scenarios = result["results"], [*result["config"]["scenarios"], "all"]
    variants = list(res)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    width = 0.8 / len(variants)
    for ax, (key, label) in zip(axes, (("position_rmse_m", "3D RMSE (m)"),
                                       ("nees_within_95_fraction", "steps with NEES < 7.81")), strict=True):
        for j, v in enumerate(variants):
            xs = [i + (j - (len(variants) - 1) / 2) * width for i in range(len(scenarios))]
            ys = [res[v][s][key]["mean"] or 0.0 for s in scenarios]
            ax.bar(xs, ys, width, label=v)
        ax.set_xticks(range(len(scenarios)), scenarios)
        ax.set_ylabel(label)
        ax.grid(axis="y", alpha=0.3)
    axes[1].axhline(0.95, color="k", ls="--", lw=1)
    axes[1].set_ylim(0.5, 1.0)
    axes[0].legend(fontsize=8)
    c = result["config"]
    fig.suptitle(f"range-error booking: surrogate perception, pure pursuit, {c['episodes']} x {c['seconds']:g} s, "
                 f"seeds {c['seed']}..")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True, help="folder for range_error_study.json and .png")
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS), help=f"bookings, from {list(VARIANTS)}")
    ap.add_argument("--scenarios", nargs="+", default=["chase", "evasive", "radar_cue"])
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--seconds", type=float, default=40.0)
    ap.add_argument("--seed", type=int, default=1000)
    ap.add_argument("--navigation", default="consumer", choices=("consumer", "rtk", "ideal"))
    args = ap.parse_args(argv)
    try:
        result = run(args.variants, args.scenarios, args.episodes, args.seconds, args.seed, args.navigation)
    except ValueError as err:
        print(f"range_error_study: {err}", file=sys.stderr)
        return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "range_error_study.json").write_text(json.dumps(result, indent=2))
    plot(result, out / "range_error_study.png")
    print(f"{'booking':24s} {'scenario':10s} {'3D RMSE m':>9s} {'NEES p50':>8s} {'in χ²95':>7s} {'in band':>7s}")
    for v, by in result["results"].items():
        for s, f in by.items():
            cells = [f[k]["mean"] for k in ("position_rmse_m", "position_nees_median", "nees_within_95_fraction",
                                            "in_standoff_fraction")]
            print(f"{v:24s} {s:10s} " + " ".join("    n/a" if c is None else f"{c:9.3f}"[-9:] for c in cells))
    print(f"wrote {out / 'range_error_study.json'} and range_error_study.png ({result['wall_s']:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
