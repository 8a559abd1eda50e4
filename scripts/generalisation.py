"""Generalisation protocol for the learned perception (numbers in the README).

    python scripts/generalisation.py --train runs/perception/data_train --test runs/perception/data_test \
        --models runs/perception --out runs/generalisation --epochs 12 --seed 0

Experiments (each writes <out>/<name>.json; finished ones are skipped on a rerun):
* ``loo_<type>``: train both models without one drone type, test on that type only;
* ``all_types``: the control for the leave-one-out rows: the same recipe trained on every type, on a
  random set of whole sequences as large as the mean leave-one-out training set (so the control has
  no more data), tested on each type alone (``by_type``) and on the ``worlds_weathers`` test slice
  (``worlds_weathers``); a leave-one-out row minus its control row is what the unseen type costs;
* ``worlds_weathers``: train on flat+blocks in sunny+rainy, test on landscape+citypark in snowy+foggy;
* ``flight_camera``: the models trained on the sim camera (82 deg), tested without retraining on
  a test set filmed with the flight camera (62.7 deg) (generated here, seed 3);
* ``unseen_colors``: the same models on payload colours never used in training (red, blue,
  yellow, white; generated here, seed 4);
* ``hd720_camera``: the same models on a 720p camera (82 deg, fx 736 px: fewer pixels per radian than
  the training camera's 1104, the opposite of the flight camera; generated here, seed 7).

``--rescore`` recomputes the test figures of finished loo_* / worlds_weathers / all_types experiments
from the checkpoints they saved (no retraining; their training figures and command are kept).

The architectures the loo_* / worlds_weathers / all_types experiments train are set by
``--payload-backbone``, ``--payload-classes``, ``--distance-input-size``, ``--distance-width``,
``--distance-blocks`` and ``--aim-weight`` (defaults: the factory defaults; the shipped models are
``--payload-backbone mobilenet_v3_large --payload-classes 3 --distance-input-size 64
--distance-width 64 --distance-blocks 4 --aim-weight 20``).
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from cuav_env.dataset.config import DatasetConfig
from cuav_env.dataset.generator import generate
from perception.checkpoints import load_distance, load_payload
from perception.data import CropSet, load_crops
from perception.distance.models import DistanceConfig
from perception.evaluate import distance_metrics, payload_metrics, predict_distance, predict_payload
from perception.evaluate_aim import aim_metrics, eval_boxes, predict_aim
from perception.payload.models import ClassifierConfig
from perception.tasks import DistanceTask, PayloadTask
from perception.train import TrainConfig, train
from perception.types import DRONE_TYPES as TYPES


def _where(data: CropSet, keep: Callable[[dict[str, Any]], bool]) -> CropSet:
    return data.subset([i for i, r in enumerate(data.rows) if keep(r)])


def _summary(pm: dict[str, Any], dm: dict[str, Any]) -> dict[str, Any]:
    return {
        "payload_accuracy": pm["accuracy"], "payload_accuracy_ge12px": pm["accuracy_ge12px"],
        "payload_accuracy_lt12px": pm["accuracy_lt12px"], "payload_accuracy_20_100m": pm["accuracy_20_100m"],
        "distance_rmse_m": dm["rmse_m"], "distance_rel_rmse": dm["rel_rmse"],
        "distance_rel_rmse_ge12px": dm["rel_rmse_ge12px"], "distance_rel_rmse_lt12px": dm["rel_rmse_lt12px"],
        # signed: an unseen airframe ranged as a larger drone farther away reads > 0
        "distance_rel_error_median_ge12px": dm["rel_error_percentiles"].get(">=12 px", {}).get("p50"),
        "distance_within_1sigma": dm.get("within_1sigma"), "n": pm["n"],
    }


class Recipe(NamedTuple):
    """What the retraining experiments train: both architectures and the schedule."""

    payload: ClassifierConfig
    distance: DistanceConfig
    train: TrainConfig
    rescore: bool = False  # load the checkpoints a finished run saved instead of training


def _train_both(train_set: CropSet, out: Path, name: str, recipe: Recipe) -> tuple[Any, Any, float | None]:
    """Both models trained on ``train_set`` (checkpoints <out>/<name>_payload.pt / _distance.pt), and the
    minutes; with ``recipe.rescore``, the saved checkpoints instead (minutes None)."""
    if recipe.rescore:
        return load_payload(out / f"{name}_payload.pt"), load_distance(out / f"{name}_distance.pt"), None
    meta = {"experiment": name, "seed": recipe.train.seed}
    payload, ps = train(PayloadTask(train_set, recipe.payload), recipe.train, out / f"{name}_payload.pt", meta,
                        arch_config=recipe.payload.to_dict())
    distance, ds = train(DistanceTask(train_set, recipe.distance), recipe.train, out / f"{name}_distance.pt", meta,
                         arch_config=recipe.distance.to_dict())
    return payload, distance, (ps["train_seconds"] + ds["train_seconds"]) / 60


def _test_both(payload: Any, distance: Any, test_set: CropSet) -> dict[str, Any]:
    if not len(test_set):
        return {"test_samples": 0}
    pm = payload_metrics(predict_payload(payload, test_set), test_set)
    d, sigma = predict_distance(distance, test_set)
    return {**_summary(pm, distance_metrics(d, test_set, sigma)), "test_samples": len(test_set)}


def _train_and_test(train_set: CropSet, test_set: CropSet, out: Path, name: str, recipe: Recipe) -> dict[str, Any]:
    payload, distance, minutes = _train_both(train_set, out, name, recipe)
    return {**_test_both(payload, distance, test_set), "train_samples": len(train_set), "train_minutes": minutes}


def _sequence_sample(data: CropSet, n_samples: int, seed: int) -> CropSet:
    """Whole sequences of ``data`` drawn at random (seeded) until about ``n_samples`` samples."""
    by_seq: dict[int, list[int]] = {}
    for i, r in enumerate(data.rows):
        by_seq.setdefault(r["sequence"], []).append(i)
    keep: list[int] = []
    for q in np.random.default_rng(seed).permutation(sorted(by_seq)):
        if len(keep) >= n_samples:
            break
        keep += by_seq[int(q)]
    return data.subset(sorted(keep))


def _control(train_all: CropSet, test_all: CropSet, out: Path, recipe: Recipe,
             test_slices: dict[str, Callable[[dict[str, Any]], bool]]) -> dict[str, Any]:
    """The same recipe on every type, with as many samples as the mean leave-one-out set, tested per slice."""
    n_loo = int(np.mean([sum(r["model"] != t for r in train_all.rows) for t in TYPES]))
    train_set = _sequence_sample(train_all, n_loo, recipe.train.seed)
    payload, distance, minutes = _train_both(train_set, out, "all_types", recipe)
    by_type = {t: _test_both(payload, distance, _where(test_all, lambda r, t=t: r["model"] == t)) for t in TYPES}
    slices = {k: _test_both(payload, distance, _where(test_all, keep)) for k, keep in test_slices.items()}
    return {"by_type": by_type, **slices, "train_samples": len(train_set), "train_minutes": minutes}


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


def _test_shipped_on_generated(models: Path, folder: Path, options: dict[str, Any], workers: int = 1
                               ) -> dict[str, Any]:
    generate(DatasetConfig.from_dict(options), folder, workers=workers)
    return _test_shipped(models, load_crops(folder))


def plot_leave_one_out(results: dict[str, Any], path: Path) -> bool:
    """Bars per type: payload accuracy (>= 12 px) and distance relative RMSE (>= 12 px), left out
    against the control; written when every loo_* row and the control are there (returns whether)."""
    if "all_types" not in results or any(f"loo_{t}" not in results for t in TYPES):
        return False
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    control = results["all_types"]["by_type"]
    x = np.arange(len(TYPES))
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.4), constrained_layout=True)
    for ax, key, label, target in ((axes[0], "payload_accuracy_ge12px", "payload accuracy, boxes >= 12 px", 0.93),
                                   (axes[1], "distance_rel_rmse_ge12px", "distance rel. RMSE, boxes >= 12 px", 0.10)):
        ax.bar(x - 0.2, [control[t].get(key) or 0.0 for t in TYPES], 0.4, label="every type trained (control)")
        ax.bar(x + 0.2, [results[f"loo_{t}"].get(key) or 0.0 for t in TYPES], 0.4, label="this type left out")
        ax.axhline(target, color="k", lw=0.8, ls="--", label="issue target")
        ax.set_xticks(x, TYPES)
        ax.set_title(label)
    axes[0].set_ylim(0.5, 1.0)
    axes[0].legend(loc="lower left", fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


def ww_train(row: dict[str, Any]) -> bool:
    """The worlds_weathers experiment's training slice."""
    return row["world"] in ("flat", "blocks") and row["weather"] in ("sunny", "rainy")


def ww_test(row: dict[str, Any]) -> bool:
    """Its test slice: the other worlds in the other weathers."""
    return row["world"] in ("landscape", "citypark") and row["weather"] in ("snowy", "foggy")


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
    ap.add_argument("--payload-backbone", default=ClassifierConfig().backbone)
    ap.add_argument("--distance-input-size", type=int, default=DistanceConfig().input_size)
    ap.add_argument("--distance-width", type=int, default=DistanceConfig().width)
    ap.add_argument("--distance-blocks", type=int, default=DistanceConfig().blocks)
    ap.add_argument("--aim-weight", type=float, default=DistanceConfig().aim_weight)
    ap.add_argument("--threads", type=int, default=TrainConfig().threads, help="torch CPU threads of the training")
    ap.add_argument("--workers", type=int, default=1, help="processes generating each test set (the same frames)")
    ap.add_argument("--rescore", action="store_true",
                    help="recompute the test figures of finished retraining experiments from their checkpoints")
    args = ap.parse_args(argv)
    try:
        return _run(ap, args, argv)
    except ValueError as err:  # bad options or input files (ConfigError is one): named, no traceback
        ap.error(str(err))


def _run(ap: argparse.ArgumentParser, args: argparse.Namespace, argv: list[str] | None) -> int:
    names = [f"loo_{t}" for t in TYPES] + ["all_types", "worlds_weathers", *SHIPPED_TEST_SETS]
    unknown = [name for name in args.only or () if name not in names]
    if unknown:
        ap.error(f"--only: {', '.join(map(repr, unknown))} not allowed; choose from {names}")
    recipe = Recipe(
        ClassifierConfig.from_dict({"backbone": args.payload_backbone, "num_classes": args.payload_classes}),
        DistanceConfig.from_dict({"input_size": args.distance_input_size, "width": args.distance_width,
                                  "blocks": args.distance_blocks, "aim_weight": args.aim_weight}),
        TrainConfig.from_dict({"epochs": args.epochs, "seed": args.seed, "threads": args.threads}), args.rescore)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    train_all, test_all = load_crops(Path(args.train)), load_crops(Path(args.test))
    jobs: dict[str, Callable[[], dict[str, Any]]] = {}
    for t in TYPES:
        jobs[f"loo_{t}"] = lambda t=t: _train_and_test(_where(train_all, lambda r: r["model"] != t),
                                                      _where(test_all, lambda r: r["model"] == t), out,
                                                      f"loo_{t}", recipe)
    jobs["all_types"] = lambda: _control(train_all, test_all, out, recipe, {"worlds_weathers": ww_test})
    jobs["worlds_weathers"] = lambda: _train_and_test(_where(train_all, ww_train), _where(test_all, ww_test),
                                                      out, "worlds_weathers", recipe)
    for name, options in SHIPPED_TEST_SETS.items():  # each generated into <out>/data_<name>
        jobs[name] = lambda name=name, options=options: _test_shipped_on_generated(
            Path(args.models), out / f"data_{name}", {"frames": args.frames, **options}, args.workers)
    command = shlex.join(["python", "scripts/generalisation.py", *(sys.argv[1:] if argv is None else argv)])
    selected = [name for name in jobs if not args.only or name in args.only]
    rescored = [name for name in selected if args.rescore and name not in SHIPPED_TEST_SETS]
    for name in rescored:
        missing = [f for f in (f"{name}.json", f"{name}_payload.pt", f"{name}_distance.pt") if not (out / f).is_file()]
        if missing:
            ap.error(f"--rescore: {name} has no finished run in {str(out)!r} (missing {', '.join(missing)}); "
                     "run it without --rescore first")
    results = {}
    for name in selected:
        path, job = out / f"{name}.json", jobs[name]
        if path.is_file() and name not in rescored:
            results[name] = json.loads(path.read_text())
            continue
        if name in rescored:  # new test figures; the training run's minutes and command stay
            old = json.loads(path.read_text())
            results[name] = {**job(), "train_minutes": old.get("train_minutes"), "command": old.get("command"),
                             "rescored_by": command}
        else:
            results[name] = {**job(), "command": command}
        path.write_text(json.dumps(results[name], indent=2) + "\n")
        print(name, json.dumps(results[name]), flush=True)
    (out / "summary.json").write_text(json.dumps(results, indent=2) + "\n")
    if plot_leave_one_out(results, out / "leave_one_out.png"):
        print(f"wrote {out / 'leave_one_out.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
