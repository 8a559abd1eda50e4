"""Generalisation protocol for the learned perception (numbers in the README).

    python scripts/generalisation.py --train runs/perception/data_train --test runs/perception/data_test \
        --models runs/perception --out runs/generalisation --epochs 12 --seed 0

Experiments (each writes <out>/<name>.json; finished ones are skipped on a rerun):
* ``loo_<type>``: train both models without one drone type, test on that type only;
* ``worlds_weathers``: train on flat+blocks in sunny+rainy, test on landscape+citypark in snowy+foggy;
* ``flight_camera``: the models trained on the sim camera (82 deg), tested without retraining on
  a test set filmed with the flight camera (62.7 deg) (generated here, seed 3);
* ``unseen_colors``: the same models on payload colours never used in training (red, blue,
  yellow, white; generated here, seed 4);
* ``hd720_camera``: the same models on a 720p camera (82 deg, fx 736 px: fewer pixels per radian than
  the training camera's 1104, the opposite of the flight camera; generated here, seed 7).
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from cuav_env.dataset.config import DatasetConfig
from cuav_env.dataset.generator import generate
from perception.checkpoints import load_distance, load_payload
from perception.data import CropSet, load_crops
from perception.distance.models import DRONE_TYPES as TYPES
from perception.distance.models import DistanceConfig
from perception.evaluate import distance_metrics, payload_metrics, predict_distance, predict_payload
from perception.evaluate_aim import aim_metrics, eval_boxes, predict_aim
from perception.payload.models import ClassifierConfig
from perception.tasks import DistanceTask, PayloadTask
from perception.train import TrainConfig, train


def _where(data: CropSet, keep: Callable[[dict[str, Any]], bool]) -> CropSet:
    return data.subset([i for i, r in enumerate(data.rows) if keep(r)])


def _summary(pm: dict[str, Any], dm: dict[str, Any]) -> dict[str, Any]:
    return {
        "payload_accuracy": pm["accuracy"], "payload_accuracy_ge12px": pm["accuracy_ge12px"],
        "payload_accuracy_lt12px": pm["accuracy_lt12px"], "payload_accuracy_20_100m": pm["accuracy_20_100m"],
        "distance_rmse_m": dm["rmse_m"], "distance_rel_rmse": dm["rel_rmse"],
        "distance_rel_rmse_ge12px": dm["rel_rmse_ge12px"], "distance_rel_rmse_lt12px": dm["rel_rmse_lt12px"],
        "distance_within_1sigma": dm.get("within_1sigma"), "n": pm["n"],
    }


def _train_and_test(train_set: CropSet, test_set: CropSet, out: Path, name: str, epochs: int, seed: int,
                    payload_classes: int = 2) -> dict[str, Any]:
    cfg = TrainConfig(epochs=epochs, seed=seed)
    meta = {"experiment": name, "seed": seed}
    payload_cfg = ClassifierConfig(num_classes=payload_classes)
    payload, ps = train(PayloadTask(train_set, payload_cfg), cfg, out / f"{name}_payload.pt", meta,
                        arch_config=payload_cfg.to_dict())
    distance, ds = train(DistanceTask(train_set, DistanceConfig()), cfg, out / f"{name}_distance.pt", meta,
                         arch_config=DistanceConfig().to_dict())
    pm = payload_metrics(predict_payload(payload, test_set), test_set)
    d, sigma = predict_distance(distance, test_set)
    dm = distance_metrics(d, test_set, sigma)
    return {**_summary(pm, dm), "train_samples": len(train_set), "test_samples": len(test_set),
            "train_minutes": (ps["train_seconds"] + ds["train_seconds"]) / 60}


def _test_shipped(models: Path, test_set: CropSet) -> dict[str, Any]:
    payload, distance = load_payload(models / "payload.pt"), load_distance(models / "distance.pt")
    pm = payload_metrics(predict_payload(payload, test_set), test_set)
    d, sigma = predict_distance(distance, test_set)
    out = {**_summary(pm, distance_metrics(d, test_set, sigma)), "test_samples": len(test_set)}
    if distance.has_aim:  # does the aim point carry over too (detector-like boxes)?
        boxes = eval_boxes(test_set, 0)
        a = aim_metrics(predict_aim(distance, test_set, boxes), boxes, test_set)
        out["aim_rmse_deg"] = {"aim": [a["aim_rmse_deg_u"], a["aim_rmse_deg_v"]],
                               "box_centre": [a["centre_rmse_deg_u"], a["centre_rmse_deg_v"]], "axes": ["u", "v"]}
    return out


SHIPPED_TEST_SETS: dict[str, dict[str, Any]] = {
    "flight_camera": {"seed": 3, "camera": {"preset": "flight"}},
    "unseen_colors": {"seed": 4, "colors": ["red", "blue", "yellow", "white"]},
    "hd720_camera": {"seed": 7, "camera": {"preset": "hd720"}},
}
"""The test sets the shipped models are tested on without retraining (generator options)."""


def _test_shipped_on_generated(models: Path, folder: Path, options: dict[str, Any]) -> dict[str, Any]:
    generate(DatasetConfig.from_dict(options), folder)
    return _test_shipped(models, load_crops(folder))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--train", default="runs/perception/data_train")
    ap.add_argument("--test", default="runs/perception/data_test")
    ap.add_argument("--models", default="runs/perception", help="folder with the main payload.pt / distance.pt")
    ap.add_argument("--out", default="runs/generalisation")
    ap.add_argument("--epochs", type=int, default=12)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--frames", type=int, default=2000, help="frames of each generated test set")
    ap.add_argument("--only", nargs="*", help="run only these experiments")
    ap.add_argument("--payload-classes", type=int, choices=(2, 3), default=2,
                    help="head of the classifiers the loo_* / worlds_weathers experiments train (3: none / "
                         "attached / hanging, as the shipped one)")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    train_all, test_all = load_crops(Path(args.train)), load_crops(Path(args.test))
    jobs: dict[str, Callable[[], dict[str, Any]]] = {}
    for t in TYPES:
        jobs[f"loo_{t}"] = lambda t=t: _train_and_test(_where(train_all, lambda r: r["model"] != t),
                                                      _where(test_all, lambda r: r["model"] == t), out,
                                                      f"loo_{t}", args.epochs, args.seed, args.payload_classes)
    jobs["worlds_weathers"] = lambda: _train_and_test(
        _where(train_all, lambda r: r["world"] in ("flat", "blocks") and r["weather"] in ("sunny", "rainy")),
        _where(test_all, lambda r: r["world"] in ("landscape", "citypark") and r["weather"] in ("snowy", "foggy")),
        out, "worlds_weathers", args.epochs, args.seed, args.payload_classes)
    for name, options in SHIPPED_TEST_SETS.items():  # each generated into <out>/data_<name>
        jobs[name] = lambda name=name, options=options: _test_shipped_on_generated(
            Path(args.models), out / f"data_{name}", {"frames": args.frames, **options})
    results = {}
    for name, job in jobs.items():
        path = out / f"{name}.json"
        if args.only and name not in args.only:
            continue
        if path.is_file():
            results[name] = json.loads(path.read_text())
            continue
        results[name] = {**job(), "command": shlex.join(["python", "scripts/generalisation.py",
                                                        *(sys.argv[1:] if argv is None else argv)])}
        path.write_text(json.dumps(results[name], indent=2) + "\n")
        print(name, json.dumps(results[name]), flush=True)
    (out / "summary.json").write_text(json.dumps(results, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
