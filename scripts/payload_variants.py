"""Compare payload-classifier variants trained on the same data: which input resolution helps?

    python scripts/payload_variants.py --train runs/perception_v2/data_train --test runs/perception_v2/data_test \
        --epochs 6 --seed 0 --json runs/payload_variants.json

Each variant is a set of :class:`~perception.payload.models.ClassifierConfig` and
:class:`~perception.train.TrainConfig` overrides (``--variants`` takes a JSON object
``{"name": {"arch": {...}, "train": {...}}}``; the default set is input 32, 64 and 96 px and the
three-way head). Prints one line per variant and writes all of them to ``--json``: accuracy
overall, at >= 12 px, per box-width bin and per payload kind, per-crop speed on one core,
epochs run and minutes. The far targets are only a few pixels wide, so a bigger input can only
help the near ones: the per-width table is the point.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import torch

from perception.data import CropSet, load_crops
from perception.evaluate import payload_metrics, predict_payload
from perception.payload.models import ClassifierConfig
from perception.train import PayloadTask, TrainConfig, train

DEFAULT_VARIANTS: dict[str, dict[str, Any]] = {
    "32 px": {"arch": {"input_size": 32}},
    "64 px (default)": {"arch": {"input_size": 64}},
    "96 px": {"arch": {"input_size": 96}},
    "64 px, three-way head": {"arch": {"input_size": 64, "num_classes": 3}},
}


def _ms_per_crop(model: torch.nn.Module, size: int, repeats: int = 100) -> float:
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        x = torch.rand(1, 3, size, size)
        with torch.inference_mode():
            model.prob_loaded(x)
            t0 = time.perf_counter()
            for _ in range(repeats):
                model.prob_loaded(x)
            return 1e3 * (time.perf_counter() - t0) / repeats
    finally:
        torch.set_num_threads(previous)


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
            **{k: m[k] for k in keep}, "ms_per_crop_one_core": _ms_per_crop(model, arch.input_size)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--train", default="runs/perception_v2/data_train")
    ap.add_argument("--test", default="runs/perception_v2/data_test")
    ap.add_argument("--epochs", type=int, default=6)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--variants", default=None, help="JSON object of variants (default: the resolution set)")
    ap.add_argument("--only", nargs="+", default=None, help="run only these variant names")
    ap.add_argument("--json", default="runs/payload_variants.json")
    args = ap.parse_args()
    try:
        variants = json.loads(args.variants) if args.variants else DEFAULT_VARIANTS
    except json.JSONDecodeError as e:
        ap.error(f"--variants: not valid JSON ({e})")
    if not isinstance(variants, dict):
        ap.error("--variants: expected a JSON object {name: {arch: {...}, train: {...}}}")
    unknown = set(args.only or ()) - set(variants)
    if unknown:
        ap.error(f"--only: {sorted(unknown)} are not variants; choose from {list(variants)}")
    train_set, test_set = load_crops(Path(args.train)), load_crops(Path(args.test))
    out = Path(args.json)
    out.parent.mkdir(parents=True, exist_ok=True)
    results: dict[str, Any] = json.loads(out.read_text()) if out.is_file() else {}
    results.update({"command": " ".join(sys.argv), "train": args.train, "test": args.test, "epochs": args.epochs,
                    "seed": args.seed})
    results.setdefault("variants", {})
    for name, spec in variants.items():
        if args.only and name not in args.only:
            continue
        r = evaluate_variant(train_set, test_set, spec, args.epochs, args.seed, out.parent / "payload_variant.pt")
        results["variants"][name] = r
        widths = "  ".join(f"{k} {v['accuracy']:.3f}" for k, v in r["accuracy_by_width"].items())
        print(f"{name:24s} acc {r['accuracy']:.3f}  >=12 px {r['accuracy_ge12px']:.3f}  "
              f"{r['ms_per_crop_one_core']:.1f} ms/crop  ({r['epochs_run']} epochs, {r['minutes']:.1f} min)\n"
              f"    by width: {widths}", flush=True)
        out.write_text(json.dumps(results, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
