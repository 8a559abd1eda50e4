"""The shared driver of the ablation scripts (``distance_variants.py``, ``payload_variants.py``).

A study trains one model per variant on the same training set and measures it on the same test
set. A variant is a JSON object ``{"arch": {...}, "train": {...}}`` of architecture-config and
:class:`~perception.train.TrainConfig` overrides; ``--variants`` replaces the script's default
set, ``--only`` runs some of them. Results go to ``--json`` after every variant; variants of an
earlier run with the same data, epochs and seed are kept, so a study can be finished in parts.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from perception.data import CropSet, join_crops, load_crops

Evaluate = Callable[[CropSet, CropSet, dict[str, Any], int, int, Path], dict[str, Any]]


def add_arguments(ap: argparse.ArgumentParser, *, train: str, test: str, epochs: int, json_path: str) -> None:
    """The options every study takes, with the script's defaults."""
    ap.add_argument("--train", default=[train], nargs="+", help="training dataset folder(s), joined")
    ap.add_argument("--test", default=test)
    ap.add_argument("--epochs", type=int, default=epochs)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--variants", default=None, help="the name of one of the script's variant sets, or a JSON "
                                                    "object of variants (default: the script's first set)")
    ap.add_argument("--only", nargs="+", default=None, help="run only these variant names")
    ap.add_argument("--json", default=json_path)
    ap.add_argument("--threads", type=int, default=None, help="torch CPU threads per training run "
                                                             "(TrainConfig.threads; default 2)")


def run_study(ap: argparse.ArgumentParser, args: argparse.Namespace, variant_sets: dict[str, dict[str, Any]],
              evaluate: Evaluate, describe: Callable[[str, dict[str, Any]], str]) -> int:
    """Train and measure each chosen variant with ``evaluate``; print ``describe(name, result)``.
    ``variant_sets`` names the script's studies ({set name: {variant name: spec}}); ``--variants``
    picks one by name or gives its own JSON, the first set is the default."""
    if args.variants is None or args.variants in variant_sets:
        variants = variant_sets[args.variants or next(iter(variant_sets))]
    else:
        try:
            variants = json.loads(args.variants)
        except json.JSONDecodeError as e:
            ap.error(f"--variants: neither a set name ({', '.join(variant_sets)}) nor valid JSON ({e})")
    if not isinstance(variants, dict):
        ap.error("--variants: expected a JSON object {name: {arch: {...}, train: {...}}}")
    unknown = set(args.only or ()) - set(variants)
    if unknown:
        ap.error(f"--only: {sorted(unknown)} are not variants; choose from {list(variants)}")
    train_set = join_crops([load_crops(Path(t)) for t in args.train])
    test_set = load_crops(Path(args.test))
    out = Path(args.json)
    out.parent.mkdir(parents=True, exist_ok=True)
    setup = {"train": args.train, "test": args.test, "epochs": args.epochs, "seed": args.seed}
    earlier = json.loads(out.read_text()) if out.is_file() else {}
    same = all(earlier.get(k) == v for k, v in setup.items())
    results: dict[str, Any] = {"command": " ".join(sys.argv), **setup,
                               "variants": earlier.get("variants", {}) if same else {}}
    for name, spec in variants.items():
        if args.only and name not in args.only:
            continue
        if args.threads is not None:  # recorded in the variant's spec beside its other training options
            spec = {**spec, "train": {**spec.get("train", {}), "threads": args.threads}}
        r = evaluate(train_set, test_set, spec, args.epochs, args.seed, out.with_suffix(".pt"))
        results["variants"][name] = r
        print(describe(name, r), flush=True)
        out.write_text(json.dumps(results, indent=2) + "\n")
    return 0
