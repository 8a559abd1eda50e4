"""Compare distance-regressor variants trained on the same data (the ablation in the README).

    python scripts/distance_variants.py --train runs/perception/data_train --test runs/perception/data_test \
        --epochs 12 --seed 0 --json runs/distance_variants.json

Each variant is a set of :class:`~perception.distance.models.DistanceConfig` and
:class:`~perception.train.TrainConfig` overrides (``--variants`` takes a JSON object
``{"name": {"arch": {...}, "train": {...}}}``; the default is the README's set). Prints one line
per variant and writes all of them to ``--json``: relative RMSE at >= 12 px, < 12 px and >= 40 px,
RMSE, epochs run and minutes. Differences of ~2 points between variants are within the spread
between seeds; the test set should not be the one the shipped figures are reported on if the
comparison picks a default (the README reports the chosen model on a second, fresh test set).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from perception.data import CropSet, load_crops
from perception.distance.models import DistanceConfig
from perception.evaluate import predict_distance
from perception.train import DistanceTask, TrainConfig, train

DEFAULT_VARIANTS: dict[str, dict[str, Any]] = {
    "pooled (old default)": {"arch": {"spatial": False}},
    "pooled, old box jitter": {"arch": {"spatial": False}, "train": {"box_shift": 0.08, "box_scale": 0.10}},
    "pooled, 64 px, width 64": {"arch": {"spatial": False, "width": 64, "input_size": 64}},
    "spatial (default)": {"arch": {"spatial": True}},
    "spatial + type head": {"arch": {"spatial": True, "type_weight": 0.3}},
}


def evaluate_variant(train_set: CropSet, test_set: CropSet, spec: dict[str, Any], epochs: int, seed: int,
                     out: Path) -> dict[str, Any]:
    """Train one variant and measure it on ``test_set``."""
    t0 = time.perf_counter()
    arch = DistanceConfig(**spec.get("arch", {}))
    cfg = TrainConfig(epochs=epochs, seed=seed, **spec.get("train", {}))
    model, summary = train(DistanceTask(train_set, arch), cfg, out, {"variant": spec}, arch_config=arch.to_dict(),
                           progress=False)
    est, _ = predict_distance(model, test_set)
    d = np.array([r["distance_m"] for r in test_set.rows])
    w = test_set.box_width()
    rel = (est - d) / d

    def rel_rmse(mask: np.ndarray) -> float | None:
        return float(np.sqrt(np.mean(rel[mask] ** 2))) if mask.any() else None

    return {"spec": spec, "epochs_run": summary["epochs_run"], "minutes": (time.perf_counter() - t0) / 60,
            "rmse_m": float(np.sqrt(np.mean((est - d) ** 2))), "rel_rmse_ge12px": rel_rmse(w >= 12),
            "rel_rmse_lt12px": rel_rmse(w < 12), "rel_rmse_ge40px": rel_rmse(w >= 40)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--train", default="runs/perception/data_train")
    ap.add_argument("--test", default="runs/perception/data_test")
    ap.add_argument("--epochs", type=int, default=12)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--variants", default=None, help="JSON object of variants (default: the README's set)")
    ap.add_argument("--json", default="runs/distance_variants.json")
    args = ap.parse_args()
    try:
        variants = json.loads(args.variants) if args.variants else DEFAULT_VARIANTS
    except json.JSONDecodeError as e:
        ap.error(f"--variants: not valid JSON ({e})")
    if not isinstance(variants, dict):
        ap.error("--variants: expected a JSON object {name: {arch: {...}, train: {...}}}")
    train_set, test_set = load_crops(Path(args.train)), load_crops(Path(args.test))
    out = Path(args.json)
    out.parent.mkdir(parents=True, exist_ok=True)
    results: dict[str, Any] = {"command": " ".join(sys.argv), "train": args.train, "test": args.test,
                               "epochs": args.epochs, "seed": args.seed, "variants": {}}
    for name, spec in variants.items():
        r = evaluate_variant(train_set, test_set, spec, args.epochs, args.seed, out.parent / "variant.pt")
        results["variants"][name] = r
        print(f"{name:28s} rel RMSE >=12 px {r['rel_rmse_ge12px']:.3f}  <12 px {r['rel_rmse_lt12px']:.3f}  "
              f">=40 px {r['rel_rmse_ge40px']:.3f}  RMSE {r['rmse_m']:.2f} m  ({r['epochs_run']} epochs, "
              f"{r['minutes']:.1f} min)", flush=True)
        out.write_text(json.dumps(results, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
