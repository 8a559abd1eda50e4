"""The radar cue with and without the ground pan-tilt camera, before the observer sees anything.

Usage: python scripts/ground_camera_cue.py [--episodes 1] [--seconds 8] [--seed 9100] [--perception learned]
       [--models ...] [--payloads ...] [--worlds ...] [--weathers ...] [--ground-camera default]
       [--json FILE] [--out DIR]

Every drone type x payload x world (``--episodes`` each; the weather cycles through ``--weathers``), each
episode flown twice on the same seed: radar alone, and radar + ground camera. The observer hovers facing
away (cuav_env/evaluation/cue.py). Prints the summary, writes the JSON (episodes + summary) and cue.png.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from cuav_env.drones.catalog import TARGET_MODELS
from cuav_env.evaluation.cue import cases, evaluate_cue
from cuav_env.evaluation.cue_plots import plot_cue_study
from cuav_env.recording import write_json


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=1, help="episodes per type x payload x world")
    ap.add_argument("--seconds", type=float, default=8.0)
    ap.add_argument("--settle", type=float, default=2.0, help="errors are scored from this time on (s)")
    ap.add_argument("--seed", type=int, default=9100)
    ap.add_argument("--perception", default="learned", help="learned (payload from the crops), classical, surrogate")
    ap.add_argument("--ground-camera", default="default", help="ground camera preset")
    ap.add_argument("--models", nargs="+", default=list(TARGET_MODELS))
    ap.add_argument("--payloads", nargs="+", default=["none", "attached", "hanging"])
    ap.add_argument("--worlds", nargs="+", default=["flat", "blocks", "landscape", "citypark"])
    ap.add_argument("--weathers", nargs="+", default=["sunny", "rainy", "snowy", "foggy"])
    ap.add_argument("--json", default=None, help="write the episodes and the summary here")
    ap.add_argument("--out", default=None, help="folder for cue.png")
    args = ap.parse_args(argv)
    if args.episodes < 1:
        ap.error(f"--episodes: {args.episodes} is not allowed; expected >= 1")
    todo = cases(args.models, args.payloads, args.worlds, args.weathers, args.episodes, args.seed)
    result = evaluate_cue(todo, ground_camera=args.ground_camera, perception=args.perception,
                          seconds=args.seconds, settle_s=args.settle)
    result["config"] = {k: getattr(args, k) for k in ("episodes", "seconds", "settle", "seed", "perception",
                                                       "ground_camera", "models", "payloads", "worlds", "weathers")}
    result["command"] = " ".join(["python", "scripts/ground_camera_cue.py", *(argv or sys.argv[1:])])
    for arm, block in result["summary"].items():
        o = block["overall"]
        print(f"{arm:24s} episodes {block['episodes']:3d}  3D RMSE median {o['error_rmse_m']['median']:.2f} m  "
              f"horizontal {o['horizontal_rmse_m']['median']:.2f} m  vertical {o['vertical_rmse_m']['median']:.2f} m")
        if o["payload_decision_s"]["n"]:
            print(f"{'':24s} payload decided in {o['payload_decision_s']['n']} episodes after "
                  f"{o['payload_decision_s']['median']:.1f} s (median), "
                  f"right {o['payload_decision_right']['mean']:.3f}; "
                  f"ground camera detected the target in {o['ground_detected_fraction']['mean']:.3f} of its frames, "
                  f"box {o['ground_box_width_px']['median']:.0f} px (median)")
    print(f"wall {result['wall_s']:.0f} s")
    if args.json:
        write_json(Path(args.json), result)
        print(f"wrote {args.json}")
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        plot_cue_study(result, out / "cue.png")
        print(f"wrote {out / 'cue.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
