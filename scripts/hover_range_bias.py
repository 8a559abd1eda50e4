"""Learned range on the flight-test geometry: a hovering target, level with a hovering observer.

The tracking evaluation's hovers are a narrow slice of what the dataset covers (the target
exactly edge-on, motionless, against the sky). This measures the distance regressor's ratio
(estimate / truth) there, for each target yaw, through the env's own data path (patch render,
detector box), so a bias seen in `cuav evaluate tracking` can be traced to the regressor.

    python scripts/hover_range_bias.py --distances 20 35 60 --yaws 12 --json runs/hover_range_bias.json
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np
from tqdm import tqdm

from cuav_env.envs.pursuit import PursuitEnv
from cuav_env.evaluation.tracking import runner
from cuav_env.sensing import TARGET_ID, SensorEstimator
from perception.learned import DEFAULT_DISTANCE, LearnedDistance


def ratios(env: PursuitEnv, est: SensorEstimator, reg: LearnedDistance, distance: float, yaw: float,
           frames: int) -> list[float]:
    """Estimate / truth over ``frames`` camera frames of a target hovering at ``distance`` and ``yaw``."""
    env.reset(seed=0, options={"observer_start": runner.OBSERVER_START,
                               "target_start": (distance, 0.0, runner.TARGET_ALTITUDE, yaw)})
    out: list[float] = []
    hover = np.zeros(4, dtype=np.float32)
    for _ in range(4 * frames):
        _, _, _, _, info = env.step(hover)
        inp = est.last_inputs
        if inp is None or inp.frame is None or not inp.frame.crops:
            continue
        tr = info["truth"]
        true = float(np.linalg.norm(np.asarray(tr["target_position"]) - np.asarray(tr["observer_position"])))
        for det, crop in zip(inp.frame.detections, inp.frame.crops, strict=True):
            if det.truth_id == TARGET_ID:
                out.append(reg.estimate(det, crop, inp.frame.intrinsics)[0] / true)
        if len(out) >= frames:
            break
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--weights", default=str(DEFAULT_DISTANCE), help="distance regressor checkpoint")
    ap.add_argument("--target", default="phantom", help="drone type")
    ap.add_argument("--distances", type=float, nargs="+", default=[20.0, 35.0, 60.0])
    ap.add_argument("--yaws", type=int, default=12, help="target yaws, evenly spaced over 360°")
    ap.add_argument("--frames", type=int, default=20, help="camera frames per (distance, yaw)")
    ap.add_argument("--json", required=True)
    args = ap.parse_args()
    reg = LearnedDistance(args.weights)
    env = PursuitEnv(scenario="approach_retreat", perception="classical", navigation="ideal", detector="perfect",
                     target={"model": args.target})
    est = SensorEstimator("ideal", "perfect", runner.EVAL_RADAR, None, distance=reg)
    env.estimator = est
    result: dict = {"command": " ".join(["python", *sys.argv]), "weights": args.weights, "target": args.target,
                    "by_distance": {}}
    jobs = [(d, k) for d in args.distances for k in range(args.yaws)]
    per: dict[float, list[float]] = {d: [] for d in args.distances}
    for d, k in tqdm(jobs, desc="hovers"):
        r = ratios(env, est, reg, d, 2 * math.pi * k / args.yaws, args.frames)
        per[d].append(float(np.median(r)) if r else float("nan"))
    for d, meds in per.items():
        m = np.asarray(meds)
        result["by_distance"][f"{d:g}"] = {"median_ratio_by_yaw": [round(float(x), 4) for x in m],
                                          "median_ratio": float(np.nanmedian(m)),
                                          "rel_rmse": float(np.sqrt(np.nanmean((m - 1.0) ** 2)))}
    env.close()
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
    for d, r in result["by_distance"].items():
        print(f"{d} m: median estimate/truth {r['median_ratio']:.3f}, relative RMSE over yaws {r['rel_rmse']:.3f}")
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
