"""Compare payload-classifier variants trained on the same data: which input resolution helps?

    python scripts/payload_variants.py --train runs/perception_v2/data_train --test runs/perception_v2/data_test \
        --epochs 6 --seed 0 --json runs/payload_variants.json

Each variant is a set of :class:`~perception.payload.models.ClassifierConfig` and
:class:`~perception.train.TrainConfig` overrides (options and ``--json`` resuming:
``variant_study.py``; the default set is input 32, 64 and 96 px and the three-way head;
``--variants backbones`` compares backbones of the factory at the shipped input and head).
Prints one line per variant and writes all of them to ``--json``: accuracy overall, at >= 12 px,
per box-width bin, payload kind and drone type, per-crop speed on one core (meaningful only when
the script runs alone), epochs run and minutes. The far targets are only a few pixels wide, so a bigger input can only
help the near ones: the per-width table is the point.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from variant_study import add_arguments, run_study

from perception.data import CropSet
from perception.evaluate import payload_metrics, predict_payload
from perception.payload.models import ClassifierConfig
from perception.speed import payload_ms_per_crop
from perception.tasks import PayloadTask
from perception.train import TrainConfig, train

DEFAULT_VARIANTS: dict[str, dict[str, Any]] = {
    "32 px": {"arch": {"input_size": 32}},
    "64 px (default)": {"arch": {"input_size": 64}},
    "96 px": {"arch": {"input_size": 96}},
    "64 px, three-way head": {"arch": {"input_size": 64, "num_classes": 3}},
}
# which backbone of the factory, at the shipped 64 px three-way head (``--variants backbones``)
BACKBONE_VARIANTS: dict[str, dict[str, Any]] = {
    "mobilenet_v3_small (shipped)": {"arch": {"num_classes": 3}},
    "mobilenet_v3_small x1.5": {"arch": {"num_classes": 3, "width_mult": 1.5}},
    "mobilenet_v3_large": {"arch": {"num_classes": 3, "backbone": "mobilenet_v3_large"}},
    "resnet18": {"arch": {"num_classes": 3, "backbone": "resnet18"}},
}


def evaluate_variant(train_set: CropSet, test_set: CropSet, spec: dict[str, Any], epochs: int, seed: int,
                     out: Path) -> dict[str, Any]:
    """Train one variant and measure it on ``test_set``."""
    t0 = time.perf_counter()
    arch = ClassifierConfig(**spec.get("arch", {}))
    cfg = TrainConfig(epochs=epochs, seed=seed, **spec.get("train", {}))
    model, summary = train(PayloadTask(train_set, arch), cfg, out, {"variant": spec}, arch_config=arch.to_dict(),
                           progress=True)
    m = payload_metrics(predict_payload(model, test_set), test_set)
    keep = ("accuracy", "accuracy_ge12px", "accuracy_20_100m", "ece", "accuracy_by_width", "accuracy_by_payload",
            "accuracy_by_model")
    return {"spec": spec, "epochs_run": summary["epochs_run"], "minutes": (time.perf_counter() - t0) / 60,
            **{k: m[k] for k in keep}, "ms_per_crop_one_core": payload_ms_per_crop(model, repeats=100)}


def _describe(name: str, r: dict[str, Any]) -> str:
    widths = "  ".join(f"{k} {v['accuracy']:.3f}" for k, v in r["accuracy_by_width"].items())
    return (f"{name:24s} acc {r['accuracy']:.3f}  >=12 px {r['accuracy_ge12px']:.3f}  "
            f"{r['ms_per_crop_one_core']:.1f} ms/crop  ({r['epochs_run']} epochs, {r['minutes']:.1f} min)\n"
            f"    by width: {widths}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_arguments(ap, train="runs/perception_v2/data_train", test="runs/perception_v2/data_test", epochs=6,
                  json_path="runs/payload_variants.json")
    return run_study(ap, ap.parse_args(), {"first": DEFAULT_VARIANTS, "backbones": BACKBONE_VARIANTS},
                     evaluate_variant, _describe)


if __name__ == "__main__":
    sys.exit(main())
