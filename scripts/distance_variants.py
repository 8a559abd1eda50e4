"""Compare distance-regressor variants trained on the same data (the ablations in the README).

    python scripts/distance_variants.py --train runs/perception/data_train --test runs/perception/data_test \
        --epochs 12 --seed 0 --json runs/distance_variants.json

The second study (border features and beta-NLL on the 94k frames; ``--train`` takes several folders):

    python scripts/distance_variants.py --train DIR [DIR ...] --test runs/perception/data_test_seed6 \
        --epochs 5 --seed 0 --variants shipped --json runs/distance_variants_v7/screen_5ep.json

Each variant is a set of :class:`~perception.distance.models.DistanceConfig` and
:class:`~perception.train.TrainConfig` overrides (options and ``--json`` resuming:
``variant_study.py``; the default set is the README's). Prints one line per variant and writes
all of them to ``--json``: relative RMSE at >= 12 px, < 12 px and >= 40 px,
RMSE, epochs run and minutes. Differences of ~2 points between variants are within the spread
between seeds; the test set should not be the one the shipped figures are reported on if the
comparison picks a default (the README reports the chosen model on a second, fresh test set).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from variant_study import add_arguments, run_study

from perception.data import CropSet
from perception.distance.models import DistanceConfig
from perception.evaluate import predict_distance
from perception.tasks import DistanceTask
from perception.train import TrainConfig, train

OLD = {"border": False, "loss": "nll"}  # the first study predates the border features and beta-NLL
DEFAULT_VARIANTS: dict[str, dict[str, Any]] = {
    "pooled (old default)": {"arch": {**OLD, "spatial": False}},
    "pooled, old box jitter": {"arch": {**OLD, "spatial": False}, "train": {"box_shift": 0.08, "box_scale": 0.10}},
    "pooled, 64 px, width 64": {"arch": {**OLD, "spatial": False, "width": 64, "input_size": 64}},
    "spatial": {"arch": {**OLD, "spatial": True}},
    "spatial + type head": {"arch": {**OLD, "spatial": True, "type_weight": 0.3}},
}
"""The first study (README, 24k frames, 12 epochs)."""

AIM = {"aim_weight": 20.0}
SHIPPED_VARIANTS: dict[str, dict[str, Any]] = {
    "nll (the v6 recipe)": {"arch": {**AIM, "border": False, "loss": "nll"}},
    "nll + border": {"arch": {**AIM, "border": True, "loss": "nll"}},
    "beta_nll 0.5 + border (default)": {"arch": {**AIM, "border": True, "loss": "beta_nll"}},
}
"""The second study (README, 94k frames, 5 epochs): ``--variants shipped``."""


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


def _describe(name: str, r: dict[str, Any]) -> str:
    return (f"{name:28s} rel RMSE >=12 px {r['rel_rmse_ge12px']:.3f}  <12 px {r['rel_rmse_lt12px']:.3f}  "
            f">=40 px {r['rel_rmse_ge40px']:.3f}  RMSE {r['rmse_m']:.2f} m  ({r['epochs_run']} epochs, "
            f"{r['minutes']:.1f} min)")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_arguments(ap, train="runs/perception/data_train", test="runs/perception/data_test", epochs=12,
                  json_path="runs/distance_variants.json")
    return run_study(ap, ap.parse_args(), {"first": DEFAULT_VARIANTS, "shipped": SHIPPED_VARIANTS},
                     evaluate_variant, _describe)


if __name__ == "__main__":
    sys.exit(main())
