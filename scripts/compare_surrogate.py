"""Does ``perception="surrogate"`` stand in for ``perception="learned"`` in the loop? The same seeded
closed-loop episodes flown with both (and the classical mode for scale), paired figures and the
speed ratio measured in this one run (README, surrogate).

    python scripts/compare_surrogate.py --out runs/surrogate_v1/compare --episodes 3 --seconds 20 \\
        --scenarios chase evasive --seed 1000

Every mode flies the scripted pure pursuit (the demo's stand-off) on the same episodes: for each
target of ``--targets`` (``model:payload[:colour]``) and scenario, episode ``i`` is reset with
``seed + i`` in every mode (:func:`policies.evaluate.evaluate_policies`), so the starts, weather,
detector and navigation draws match and only the perception differs. Writes ``compare.json``
(every episode's figures, per-mode summaries, wall time and steps per second) and ``compare.png``
(each episode's figure under learned against surrogate).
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

from cuav_env.config import EnvConfig  # noqa: E402
from policies import EVAL_SEED, make_policy  # noqa: E402
from policies.evaluate import evaluate_policies, summarise  # noqa: E402
from policies.scripted import standoff_for  # noqa: E402

MODES = ("learned", "surrogate", "classical")
TARGETS = ("phantom:hanging:orange", "inspire:none", "mavic:attached:black", "fpv:none", "quadrotor:hanging:grey")
FIGURES = (("position_rmse_m", "3D RMSE of the belief (m)"), ("range_rmse_m", "range RMSE of the belief (m)"),
           ("payload_right_fraction", "payload belief on the right side"),
           ("in_standoff_fraction", "time in the stand-off band"), ("track_fraction", "time with a track"))


def target_options(spec: str) -> dict[str, Any]:
    """``model:payload[:colour]`` as the env's target options."""
    parts = spec.split(":")
    if len(parts) not in (2, 3):
        raise ValueError(f"targets: {spec!r} is not allowed; expected model:payload or model:payload:colour")
    out = {"model": parts[0], "payload": parts[1]}
    if len(parts) == 3:
        out["payload_color"] = parts[2]
    return out


def figure(episodes: list[dict[str, Any]], path: Path) -> None:
    """Each episode's figure under learned (x) against surrogate (y), one panel per figure."""
    fig, axes = plt.subplots(1, len(FIGURES), figsize=(4 * len(FIGURES), 4))
    key = {(e["target"], e["scenario"], e["seed"], e["mode"]): e for e in episodes}
    for ax, (name, label) in zip(axes, FIGURES, strict=True):
        xs, ys, cs = [], [], []
        for (target, scenario, seed, mode), e in key.items():
            other = key.get((target, scenario, seed, "surrogate"))
            if mode != "learned" or other is None or e.get(name) is None or other.get(name) is None:
                continue
            xs.append(e[name])
            ys.append(other[name])
            cs.append(f"C{TARGETS.index(target) if target in TARGETS else 0}")
        if xs:
            lo, hi = min(xs + ys), max(xs + ys)
            ax.plot([lo, hi], [lo, hi], "k--", lw=0.8)
            ax.scatter(xs, ys, c=cs, s=18)
        ax.set(xlabel=f"learned: {label}", ylabel="surrogate", title=label)
    fig.suptitle("the same episodes under perception=learned and perception=surrogate (colour: target)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--targets", nargs="+", default=list(TARGETS))
    ap.add_argument("--scenarios", nargs="+", default=["chase", "evasive"])
    ap.add_argument("--modes", nargs="+", default=list(MODES), choices=MODES)
    ap.add_argument("--episodes", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--seed", type=int, default=EVAL_SEED)
    args = ap.parse_args(argv)
    try:
        targets = {spec: target_options(spec) for spec in args.targets}
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    policy = make_policy("pure_pursuit", standoff=standoff_for(EnvConfig().reward.standoff))
    episodes: list[dict[str, Any]] = []
    wall: dict[str, float] = {m: 0.0 for m in args.modes}
    steps: dict[str, int] = {m: 0 for m in args.modes}
    for spec, target in targets.items():
        for mode in args.modes:
            t0 = time.perf_counter()
            res = evaluate_policies({"pure_pursuit": policy}, {"perception": mode, "target": target}, args.scenarios,
                                    args.episodes, args.seed, args.seconds)
            wall[mode] += time.perf_counter() - t0
            for e in res["episodes"]:
                steps[mode] += int(e["steps"])
                episodes.append({**e, "mode": mode, "target": spec})
            print(f"{spec} {mode}: {time.perf_counter() - t0:.0f} s")
    summary = {m: summarise([e for e in episodes if e["mode"] == m], args.seed) for m in args.modes}
    per_target = {spec: {m: summarise([e for e in episodes if e["mode"] == m and e["target"] == spec], args.seed)
                         for m in args.modes} for spec in targets}
    command = "python scripts/compare_surrogate.py " + " ".join(argv if argv is not None else sys.argv[1:])
    out = {"command": command, "config": {k: (str(v) if isinstance(v, Path) else v) for k, v in vars(args).items()},
           "wall_s": wall, "steps": steps, "steps_per_s": {m: steps[m] / wall[m] for m in args.modes if wall[m] > 0},
           "summary": summary, "by_target": per_target, "episodes": episodes}
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "compare.json").write_text(json.dumps(out, indent=1) + "\n")
    figure(episodes, args.out / "compare.png")
    names = [n for n, _ in FIGURES] + ["payload_decision_s", "payload_decision_right"]
    print(f"{'figure':26s} " + " ".join(f"{m:>20s}" for m in args.modes))
    for name in names:
        cells = []
        for m in args.modes:
            s = summary[m][name]
            cells.append("n/a" if s["mean"] is None else f"{s['mean']:.3f} [{s['ci90'][0]:.3f}, {s['ci90'][1]:.3f}]"
                         if s["ci90"] else f"{s['mean']:.3f}")
        print(f"{name:26s} " + " ".join(f"{c:>20s}" for c in cells))
    print("steps per second: " + ", ".join(f"{m} {out['steps_per_s'][m]:.1f}" for m in out["steps_per_s"]))
    if "learned" in wall and "surrogate" in wall and wall["surrogate"] > 0:
        print(f"surrogate / learned speed: {out['steps_per_s']['surrogate'] / out['steps_per_s']['learned']:.1f}x")
    print(f"wrote {args.out / 'compare.json'} and {args.out / 'compare.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
