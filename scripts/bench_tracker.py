"""Benchmark the tracker's per-measurement update (predict + gate + update) and its neighbours.

Usage: python scripts/bench_tracker.py [--n 3000] [--repeats 5] [--json FILE]

Reports microseconds per measurement (median and best over the repeats) for:
  kf_lean        ConstantVelocityKF.process, numpy hot path (the default)   -- target <= 100 us
  kf_filterpy    the same through filterpy's generic KalmanFilter predict()/update()
  imm_lean       IMMKF.process (constant velocity + hover, motion='imm')    -- target <= 100 us
  manager_1x1    TrackManager.step with one confirmed track and one measurement per scan
  camera_meas    building a PositionMeasurement from camera (range, az, el) + covariance
  *_no_bearing   kf_lean / imm_lean on the same measurements without their camera origin, so without
                 the bearing gate: the gate's cost as a ratio measured in the same run
  *_consider     kf_lean / imm_lean on the same measurements with half the range variance as a correlated
                 part, tracked with its Schmidt consider state (correlation_time_s 1.37 s): its cost as a
                 ratio against the default, alternated in the same run
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import statistics
import time

import numpy as np

from perception.geometry import Mount, Pose, camera_xyz_to_rae
from perception.tracking import (
    KalmanConfig,
    PositionMeasurement,
    TrackManager,
    camera_measurement,
    make_filter,
)


def _measurements(
    n: int, seed: int = 0
) -> tuple[list[PositionMeasurement], list[np.ndarray], Pose, np.ndarray]:
    rng = np.random.default_rng(seed)
    cam = Pose(np.array([0.0, 0.0, 30.0]), Mount().rotation_body_camera)
    cov = np.diag([9.0, math.radians(0.3) ** 2, math.radians(0.3) ** 2])
    ms, raes = [], []
    for k in range(n):
        t = k / 30
        p = np.array([60.0 + 2.0 * math.sin(0.2 * t), 5.0 * math.cos(0.1 * t), 40.0])
        rae = rng.multivariate_normal(camera_xyz_to_rae(cam.apply_inverse(p)), cov)
        raes.append(rae)
        ms.append(camera_measurement(t, rae, cov, cam))
    return ms, raes, cam, cov


def _time(fn, n: int, repeats: int) -> dict[str, float]:
    runs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        runs.append((time.perf_counter() - t0) / n * 1e6)
    return {"median_us": statistics.median(runs), "best_us": min(runs)}


def _alternating(n: int, repeats: int, pairs: dict[str, tuple]) -> dict[str, tuple[list[float], list[float]]]:
    """Best µs per measurement of each pair's two runs, one run of each in turn ``repeats`` times, so that a
    machine's drift hits both alike: {name: (first's runs, second's runs)}."""
    out: dict[str, tuple[list[float], list[float]]] = {name: ([], []) for name in pairs}
    for _ in range(repeats):
        for name, (first, second) in pairs.items():
            out[name][0].append(_time(first, n, 1)["best_us"])
            out[name][1].append(_time(second, n, 1)["best_us"])
    return out


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=3000, help="measurements per run")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--json", metavar="FILE", help="also write the results as JSON")
    args = ap.parse_args(argv)
    if args.n < 10 or args.repeats < 1:
        raise SystemExit("--n must be >= 10 and --repeats >= 1")
    ms, raes, cam, cov = _measurements(args.n)
    no_origin = [PositionMeasurement(m.t, m.z, m.R, m.source) for m in ms]
    split = [camera_measurement(k / 30, rae, cov, cam, range_correlated_share=0.5) for k, rae in enumerate(raes)]

    def kf_run(hot_path: str, motion: str = "cv", stream: list[PositionMeasurement] = ms,
               correlation_time_s: float | None = None):
        def run() -> None:
            kf = make_filter(KalmanConfig(hot_path=hot_path, motion=motion, correlation_time_s=correlation_time_s))
            for m in stream:
                kf.process(m)

        return run

    def manager_run() -> None:
        tm = TrackManager()
        for m in ms:
            tm.step(m.t, [m])

    def meas_run() -> None:
        for k, rae in enumerate(raes):
            camera_measurement(k / 30, rae, cov, cam)

    results = {
        "kf_lean": _time(kf_run("lean"), args.n, args.repeats),
        "kf_filterpy": _time(kf_run("filterpy"), args.n, args.repeats),
        "imm_lean": _time(kf_run("lean", "imm"), args.n, args.repeats),
        "manager_1x1": _time(manager_run, args.n, args.repeats),
        "camera_meas": _time(meas_run, args.n, args.repeats),
    }
    motions = (("kf_lean", "cv"), ("imm_lean", "imm"))
    gate = _alternating(args.n, args.repeats, {name: (kf_run("lean", motion), kf_run("lean", motion, no_origin))
                                               for name, motion in motions})
    for name, (with_gate, without) in gate.items():
        results[f"{name}_no_bearing"] = {"median_us": statistics.median(without), "best_us": min(without),
                                         "bearing_gate_cost_ratio": statistics.median(
                                             [a / b for a, b in zip(with_gate, without, strict=True)])}
    consider = _alternating(args.n, args.repeats, {name: (kf_run("lean", motion), kf_run("lean", motion, split, 1.37))
                                                   for name, motion in motions})
    for name, (plain, with_state) in consider.items():
        results[f"{name}_consider"] = {"median_us": statistics.median(with_state), "best_us": min(with_state),
                                       "consider_cost_ratio": statistics.median(
                                           [b / a for a, b in zip(plain, with_state, strict=True)])}
    out = {
        "benchmark": "tracker_update",
        "unit": "us_per_measurement",
        "n": args.n,
        "repeats": args.repeats,
        "target_us": 100.0,
        "meets_target": results["kf_lean"]["median_us"] <= 100.0,
        "imm_meets_target": results["imm_lean"]["median_us"] <= 100.0,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "machine": platform.machine(),
        "processor": platform.processor() or platform.machine(),
        "results": results,
    }
    for name, r in results.items():
        ratio, cost = r.get("bearing_gate_cost_ratio"), r.get("consider_cost_ratio")
        extra = "" if ratio is None else f"   with the gate / without: {ratio:.3f}"
        extra += "" if cost is None else f"   with the consider state / without: {cost:.3f}"
        print(f"{name:20s} median {r['median_us']:7.1f} us   best {r['best_us']:7.1f} us{extra}")
    print(f"target <= 100 us per measurement: kf_lean {'met' if out['meets_target'] else 'NOT met'}, "
          f"imm_lean {'met' if out['imm_meets_target'] else 'NOT met'}")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(out, f, indent=2)
    return out


if __name__ == "__main__":
    main()
