"""Fit the scales of a distance regressor's sigma on held-out data, one per bin of box width, and
write the calibrated checkpoint (README, distance; ``perception.distance.calibration``).

    python scripts/calibrate_distance.py runs/perception_v14/distance_ens2.pt \\
        --data runs/perception_v15/data_calib_s30 --out runs/perception_v16/distance_ens2_calw5.pt \\
        --json runs/perception_v16/calibration_w5.json

In each of ``--bins`` equal-count bins of the angular box width (w / fx; ``--bins 1``: one scale
for all), the scale makes 68.27 % of the errors on ``--data`` fall within 1 sigma. ``--data`` must be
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
from perception.distance.calibration import ONE_SIGMA, coverage, fit_width_sigma_scale, scaled_sigma
from perception.distance.sigma_scale import SigmaScale
from perception.evaluate import predict_distance
from perception.inputs import geometry_tensor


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
            out[name] = _coverage_row(true[m], pred[m], sigma[m])
    return out


def bin_table(scale: SigmaScale, true: np.ndarray, pred: np.ndarray, sigma: np.ndarray, after: np.ndarray,
              angular: np.ndarray, fx: np.ndarray) -> list[dict[str, Any]]:
    """Per width bin: its bounds (w / fx, and px at the data's median fx), the scale, and the
    coverage before (``sigma``) and after (``after``)."""
    index, f = scale.bin_of(angular), float(np.median(fx))
    bounds = [0.0, *scale.edges, None]  # None: no upper bound (JSON has no infinity)
    return [{"from_w_over_fx": bounds[k], "to_w_over_fx": bounds[k + 1], "from_px": bounds[k] * f,
             "to_px": None if bounds[k + 1] is None else bounds[k + 1] * f, "sigma_scale": scale.scales[k],
             "before": _coverage_row(true[m], pred[m], sigma[m]), "after": _coverage_row(true[m], pred[m], after[m])}
            for k in range(len(scale.scales)) if (m := index == k).any()]


def _coverage_row(true: np.ndarray, pred: np.ndarray, sigma: np.ndarray) -> dict[str, Any]:
    return {"n": len(true), "within_1sigma": coverage(true, pred, sigma),
            "within_2sigma": coverage(true, pred, sigma, 2.0), "mean_sigma_m": float(np.mean(sigma))}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("weights", type=Path, help="an uncalibrated distance checkpoint (one regressor or an ensemble)")
    ap.add_argument("--data", type=Path, nargs="+", required=True, help="held-out dataset folder(s)")
    ap.add_argument("--out", type=Path, required=True, help="the calibrated checkpoint to write")
    ap.add_argument("--json", type=Path, help="write the scale and the coverage before and after here")
    ap.add_argument("--target", type=float, default=ONE_SIGMA, help="fraction within 1 sigma to reach (0.6827)")
    ap.add_argument("--bins", type=int, default=5, help="equal-count bins of box width, one scale each (1: one "
                                                        "scale for all; default 5)")
    args = ap.parse_args(argv)
    command = "python scripts/calibrate_distance.py " + " ".join(argv if argv is not None else sys.argv[1:])
    try:
        if "sigma_scale" in read_checkpoint(args.weights, "distance")["config"]:
            raise ValueError(f"weights: {str(args.weights)!r} is already calibrated; give the uncalibrated checkpoint")
        used = training_seeds(checkpoint_meta(args.weights, "distance"))
        for folder in args.data:
            if not (Path(folder) / "manifest.csv").is_file():
                raise ValueError(f"--data: {str(Path(folder) / 'manifest.csv')!r} does not exist; give a dataset "
                                 "folder (cuav dataset generate)")
            seed = data_seed(folder)
            if seed is None or seed in used:
                raise ValueError(f"--data: {str(folder)!r} has generator seed {seed!r}; a calibration set needs a "
                                 f"recorded seed none of the training sets used ({sorted(used)})")
        net = load_distance(args.weights)
        data = join_crops([load_crops(f) for f in args.data])
        print(f"predicting {len(data)} crops from {', '.join(map(str, args.data))} ...", flush=True)
        pred, sigma = predict_distance(net, data)
        true = np.array([r["distance_m"] for r in data.rows], float)
        fx = np.array([r["fx"] for r in data.rows], float)
        width = data.box_width()
        geom = geometry_tensor([(r["box_x0"], r["box_y0"], r["box_x1"], r["box_y1"]) for r in data.rows], fx,
                               [r["image_width"] for r in data.rows], [r["image_height"] for r in data.rows])
        angular = np.exp(-geom[:, 0].numpy().astype(float))  # w / fx as the net sees it (its first feature)
        scale = fit_width_sigma_scale(true, pred, sigma, angular, args.bins, args.target)
    except ValueError as err:
        ap.error(str(err))
    after = scaled_sigma(pred, sigma, scale.for_widths(angular))
    result = {"weights": str(args.weights), "data": " ".join(map(str, args.data)), "n": len(data),
              "target": args.target, "sigma_scale": scale.to_config(), "fx_px": float(np.median(fx)),
              "command": command, "before": coverage_table(true, pred, sigma, width),
              "after": coverage_table(true, pred, after, width),
              "bins": bin_table(scale, true, pred, sigma, after, angular, fx)}
    save_calibrated_distance(args.weights, args.out, scale,
                             {k: result[k] for k in ("command", "data", "n", "target", "fx_px", "before", "after",
                                                     "bins")})
    for when in ("before", "after"):
        row = result[when]["all"]
        print(f"{when:6s}: within 1 sigma {row['within_1sigma']:.3f}, within 2 sigma {row['within_2sigma']:.3f}, "
              f"mean sigma {row['mean_sigma_m']:.2f} m")
    for row in result["bins"]:
        upper = "up" if row["to_px"] is None else f"{row['to_px']:.1f}"
        print(f"  {row['from_px']:6.1f}-{upper:>6s} px: n {row['before']['n']:5d}, scale "
              f"{row['sigma_scale']:.3f}, within 1 sigma {row['before']['within_1sigma']:.3f} -> "
              f"{row['after']['within_1sigma']:.3f}")
    print(f"wrote {args.out}: sigma scale {scale.describe(result['fx_px'])} fitted on {len(data)} crops")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
