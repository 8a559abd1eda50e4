"""Fit one scale for a distance regressor's sigma on held-out data and write the calibrated
checkpoint (README, distance; ``perception.distance.calibration``).

    python scripts/calibrate_distance.py runs/perception_v14/distance_ens2.pt \\
        --data runs/perception_v15/data_calib_s30 --out runs/perception_v15/distance_ens2_cal.pt \\
        --json runs/perception_v15/calibration.json

The scale makes 68.27 % of the errors on ``--data`` fall within 1 sigma. ``--data`` must be
generated with a seed none of the checkpoint's training sets used (checked against the
generator seeds recorded in its meta), and should not be a set the model is then tested on.
The weights are unchanged; the new checkpoint records the scale, the data and this command.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from perception.checkpoints import checkpoint_meta, load_distance, read_checkpoint, save_calibrated_distance
from perception.data import join_crops, load_crops
from perception.distance.calibration import ONE_SIGMA, coverage, fit_sigma_scale, scaled_sigma
from perception.evaluate import predict_distance


def training_seeds(meta: dict[str, Any]) -> set[int]:
    """Generator seeds of every set the checkpoint (or any ensemble member) was trained on."""
    seeds = set()
    for m in [meta, *meta.get("members", [])]:
        for info in [m.get("data_info"), *m.get("data_info_all", {}).values()]:
            if isinstance(info, dict) and isinstance(info.get("seed"), int):
                seeds.add(info["seed"])
    return seeds


def data_seed(folder: Path) -> int | None:
    """The generator seed recorded in ``folder/dataset.json`` (None when it is not recorded)."""
    info = folder / "dataset.json"
    return json.loads(info.read_text()).get("config", {}).get("seed") if info.is_file() else None


def coverage_table(true: np.ndarray, pred: np.ndarray, sigma: np.ndarray, width: np.ndarray) -> dict[str, Any]:
    """Fractions within 1 and 2 sigma, over all and at >= / < 12 px box width, and the mean sigma."""
    out = {}
    for name, m in (("all", np.ones_like(true, bool)), ("ge12px", width >= 12), ("lt12px", width < 12)):
        if m.any():
            out[name] = {"n": int(m.sum()), "within_1sigma": coverage(true[m], pred[m], sigma[m]),
                         "within_2sigma": coverage(true[m], pred[m], sigma[m], 2.0),
                         "mean_sigma_m": float(np.mean(sigma[m]))}
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("weights", type=Path, help="an uncalibrated distance checkpoint (one regressor or an ensemble)")
    ap.add_argument("--data", type=Path, nargs="+", required=True, help="held-out dataset folder(s)")
    ap.add_argument("--out", type=Path, required=True, help="the calibrated checkpoint to write")
    ap.add_argument("--json", type=Path, help="write the scale and the coverage before and after here")
    ap.add_argument("--target", type=float, default=ONE_SIGMA, help="fraction within 1 sigma to reach (0.6827)")
    args = ap.parse_args(argv)
    command = "python scripts/calibrate_distance.py " + " ".join(argv if argv is not None else sys.argv[1:])
    try:
        if "sigma_scale" in read_checkpoint(args.weights, "distance")["config"]:
            raise ValueError(f"weights: {str(args.weights)!r} is already calibrated; give the uncalibrated checkpoint")
        used = training_seeds(checkpoint_meta(args.weights, "distance"))
        for folder in args.data:
            seed = data_seed(folder)
            if seed is None or seed in used:
                raise ValueError(f"--data: {str(folder)!r} has generator seed {seed!r}; a calibration set needs a "
                                 f"recorded seed none of the training sets used ({sorted(used)})")
        net = load_distance(args.weights)
        data = join_crops([load_crops(f) for f in args.data])
        print(f"predicting {len(data)} crops from {', '.join(map(str, args.data))} ...", flush=True)
        pred, sigma = predict_distance(net, data)
        true = np.array([r["distance_m"] for r in data.rows], float)
        scale = fit_sigma_scale(true, pred, sigma, args.target)
    except ValueError as err:
        ap.error(str(err))
    width = data.box_width()
    result = {"weights": str(args.weights), "data": " ".join(map(str, args.data)), "n": len(data),
              "target": args.target, "sigma_scale": scale, "command": command,
              "before": coverage_table(true, pred, sigma, width),
              "after": coverage_table(true, pred, scaled_sigma(pred, sigma, scale), width)}
    save_calibrated_distance(args.weights, args.out, scale,
                             {k: result[k] for k in ("command", "data", "n", "target", "before", "after")})
    for when in ("before", "after"):
        row = result[when]["all"]
        print(f"{when:6s}: within 1 sigma {row['within_1sigma']:.3f}, within 2 sigma {row['within_2sigma']:.3f}, "
              f"mean sigma {row['mean_sigma_m']:.2f} m")
    print(f"wrote {args.out}: sigma scale {scale:.3f} fitted on {len(data)} crops")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
