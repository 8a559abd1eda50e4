"""How hard the scenario's target manoeuvres: its acceleration, the number a tracker's process noise
(``PerceptionConfig.accel_std``) has to be set against.

Flies episodes of a scenario with the oracle estimator (no rendering of the pipeline's inputs, so it
is fast) and the built-in pursuit policy, differentiates the target's true velocity over windows of
``--window`` seconds and prints the percentiles of the acceleration magnitude and its RMS per axis.

    python scripts/target_motion.py --scenario chase --episodes 10 --json runs/target_motion_chase.json
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
from tqdm import tqdm

from cuav_env.envs.pursuit import PursuitEnv
from policies.scripted import PurePursuit

PERCENTILES = (50, 90, 99, 100)


def target_accelerations(scenario: str, seed: int, seconds: float, window_s: float) -> np.ndarray:
    """(N, 3) target accelerations (m/s²) of one episode, each the velocity change over ``window_s``."""
    env = PursuitEnv(scenario=scenario, perception="oracle")
    policy = PurePursuit()
    obs, info = env.reset(seed=seed)
    vel = [np.asarray(info["truth"]["target_velocity"], dtype=float)]
    for _ in range(int(round(seconds * env.config.control_hz))):
        obs, _, terminated, truncated, info = env.step(policy(obs))
        vel.append(np.asarray(info["truth"]["target_velocity"], dtype=float))
        if terminated or truncated:
            break
    lag = max(1, int(round(window_s * env.config.control_hz)))
    env.close()
    v = np.asarray(vel)
    return (v[lag:] - v[:-lag]) / (lag / env.config.control_hz)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="chase", choices=("chase", "evasive", "hover", "approach_retreat"))
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--seconds", type=float, default=60.0, help="length of each episode (s)")
    ap.add_argument("--window", type=float, default=0.2, help="differentiation window (s)")
    ap.add_argument("--seed", type=int, default=0, help="episode k uses seed + k")
    ap.add_argument("--json", default=None, help="write the figures here")
    args = ap.parse_args(argv)
    if args.episodes < 1 or not args.seconds > 0 or not args.window > 0:
        print("target_motion: --episodes must be >= 1, --seconds and --window > 0", file=sys.stderr)
        return 2
    acc = np.concatenate([target_accelerations(args.scenario, args.seed + k, args.seconds, args.window)
                          for k in tqdm(range(args.episodes), desc=f"{args.scenario} episodes", unit="episode")])
    mag = np.linalg.norm(acc, axis=1)
    result = {"scenario": args.scenario, "episodes": args.episodes, "seconds": args.seconds, "seed": args.seed,
              "window_s": args.window, "samples": int(mag.size),
              "acceleration_percentiles_m_s2": {str(p): float(np.percentile(mag, p)) for p in PERCENTILES},
              "acceleration_rms_per_axis_m_s2": np.sqrt(np.mean(acc**2, axis=0)).tolist(),
              "fraction_above_m_s2": {str(a): float(np.mean(mag > a)) for a in (4.0, 8.0, 12.0)}}
    pct = result["acceleration_percentiles_m_s2"]
    print(f"{args.scenario}: target acceleration over {args.window:g} s windows, {mag.size} samples: "
          + ", ".join(f"p{p} {pct[str(p)]:.1f}" for p in PERCENTILES) + " m/s²; RMS per axis "
          + " / ".join(f"{x:.2f}" for x in result["acceleration_rms_per_axis_m_s2"]) + " m/s²; above 4 / 8 / 12: "
          + " / ".join(f"{100 * f:.1f} %" for f in result["fraction_above_m_s2"].values()))
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(result, indent=2))
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
