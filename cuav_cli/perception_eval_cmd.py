"""``cuav evaluate perception``: the payload and distance figures of a pair of checkpoints on a dataset, JSON + PNGs."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from cuav_cli.perception_cmd import command_line, dataset_info
from perception.validation import check_output


def _share(x: float | None, scale: float = 100.0, unit: str = " %", digits: int = 2) -> str:
    return "n/a" if x is None else f"{x * scale:.{digits}f}{unit}"


def summary_lines(result: dict[str, Any]) -> list[str]:
    """The evaluation's headline figures as printed by ``cuav evaluate perception`` (``n/a`` where a
    set has no sample of that kind)."""
    p, d = result["payload"], result["distance"]
    published = (f"{d['baseline_rmse_m']:.2f} m" if "baseline_rmse_m" in d else "not run (--baseline none)")
    cut = d.get("n_cut_by_border_ge12px", 0)
    whole = (f" (whole boxes {_share(d.get('rel_rmse_ge12px_whole_box'))}; the {cut} cut by the image border hold "
             f"{_share(d.get('cut_share_of_sq_rel_error_ge12px'), digits=0)} of its squared error)") if cut else ""
    return [f"payload accuracy {p['accuracy']:.3f} (>= 12 px {_share(p['accuracy_ge12px'], 1, '', 3)}, "
            f"20-100 m {_share(p['accuracy_20_100m'], 1, '', 3)})",
            f"distance RMSE {d['rmse_m']:.2f} m; relative RMSE >= 12 px {_share(d['rel_rmse_ge12px'])}{whole}, "
            f"< 12 px {_share(d['rel_rmse_lt12px'])}; classical {d['classical_rmse_m']:.2f} m; "
            f"published CNN {published}"]


def training_seeds(meta: Any) -> set[int]:
    """The generator seeds of every dataset a checkpoint's metadata says it (or a checkpoint it was
    fine-tuned or combined from) was trained on: each ``data_info`` / ``data_info_all`` entry, at any depth."""
    seeds: set[int] = set()
    if isinstance(meta, dict):
        for key, value in meta.items():
            if key == "data_info" and isinstance(value, dict) and isinstance(value.get("seed"), int):
                seeds.add(value["seed"])
            elif key == "data_info_all" and isinstance(value, dict):
                seeds |= {v["seed"] for v in value.values() if isinstance(v, dict) and isinstance(v.get("seed"), int)}
            else:
                seeds |= training_seeds(value)
    elif isinstance(meta, list):
        for value in meta:
            seeds |= training_seeds(value)
    return seeds


def evaluate_perception(data: Path, out_dir: Path, payload_weights: Path, distance_weights: Path,
                        baseline_weights: Path | None = None) -> dict[str, Any]:
    """All perception metrics on the dataset ``data``: JSON-ready dict, and PNGs in ``out_dir``."""
    from perception.checkpoints import checkpoint_meta, load_distance, load_payload, load_published_distance
    from perception.data import AIM_COLUMNS, load_crops
    from perception.distance.calibration import plot_coverage
    from perception.evaluate import (
        distance_metrics,
        payload_metrics,
        predict_classical,
        predict_distance,
        predict_payload_classes,
        predict_published,
        prob_loaded_from_classes,
        three_way_metrics,
    )
    from perception.evaluate_plots import plot_confusion, plot_confusion_grid, plot_distance
    from perception.evaluate_sequences import sequence_payload_metrics

    out_dir.mkdir(parents=True, exist_ok=True)
    crops = load_crops(data)
    t0 = time.perf_counter()
    payload_model = load_payload(payload_weights)
    distance_model = load_distance(distance_weights)
    class_probs = predict_payload_classes(payload_model, crops)
    prob = prob_loaded_from_classes(class_probs)
    dist, sigma = predict_distance(distance_model, crops)
    classical = predict_classical(crops)
    pm = payload_metrics(prob, crops)
    pm["track_belief"] = sequence_payload_metrics(prob, crops)
    dm = distance_metrics(dist, crops, sigma)
    cm = distance_metrics(classical, crops)
    result: dict[str, Any] = {
        "data": str(data), "data_info": dataset_info(data), "samples": len(crops),
        "weights": {"payload": str(payload_weights), "distance": str(distance_weights)},
        "payload": pm,
        "distance": {**dm, "classical_rmse_m": cm["rmse_m"], "classical": cm},
    }
    preds = {"ours": dist, "classical (0.5 m)": classical}
    if baseline_weights is not None:
        base = predict_published(load_published_distance(baseline_weights), crops)
        bm = distance_metrics(base, crops)
        result["distance"]["baseline_rmse_m"] = bm["rmse_m"]
        result["distance"]["baseline"] = bm
        result["weights"]["baseline"] = str(baseline_weights)
        preds["published CNN"] = base
    has_angles = all(isinstance(r.get(k), float) for r in crops.rows for k in AIM_COLUMNS)
    if distance_model.has_aim and not has_angles:  # real data often lacks them: the aim figures are left out
        result["distance"]["aim"] = {"skipped": f"the data lacks the columns {list(AIM_COLUMNS)} in some rows"}
        print(f"aim head: not evaluated (the data lacks {', '.join(AIM_COLUMNS)} in some rows)")
    elif distance_model.has_aim:  # angles: the aim head against the box centre (exact and detector-like boxes)
        from perception.evaluate_aim import aim_metrics, eval_boxes, predict_aim

        result["distance"]["aim"] = {}
        for key, seed in (("exact_boxes", None), ("detector_boxes", 0)):
            boxes = eval_boxes(crops, seed)
            result["distance"]["aim"][key] = aim_metrics(predict_aim(distance_model, crops, boxes), boxes, crops)
    result["seconds"] = time.perf_counter() - t0
    kinds = [("payload", "payload", payload_weights), ("distance", "distance", distance_weights)]
    if baseline_weights is not None:
        kinds.append(("baseline", "published_distance", baseline_weights))
    for name, kind, path in kinds:
        result.setdefault("training", {})[name] = {k: v for k, v in checkpoint_meta(path, kind).items()
                                                   if k in ("command", "data", "seed", "train_seconds", "epochs_run")}
    plot_confusion(pm["confusion"]["matrix"], pm["confusion"]["labels"], out_dir / "confusion.png",
                   f"payload, accuracy {pm['accuracy']:.3f}")
    if class_probs.shape[1] == 3:  # the head's own classes, beside the loaded/unloaded decision
        pm["three_way"] = three_way_metrics(class_probs, crops)
        plot_confusion(pm["three_way"]["confusion"]["matrix"], pm["three_way"]["confusion"]["labels"],
                       out_dir / "confusion_3way.png", f"none / attached / hanging, accuracy "
                       f"{pm['three_way']['accuracy']:.3f}")
    for key in ("model", "payload", "world", "weather"):
        plot_confusion_grid(pm["confusion_by_slice"], out_dir / f"confusion_by_{key}.png", f"{key}=")
    true = np.array([r["distance_m"] for r in crops.rows])
    plot_distance(true, preds, crops.box_width(), out_dir / "distance.png")
    plot_coverage(true, dist, sigma, crops.box_width(), out_dir / "distance_sigma.png")
    return result


def _cmd_evaluate(args: argparse.Namespace) -> int:
    from perception.learned import DEFAULT_BASELINE, DEFAULT_DISTANCE, default_payload

    check_output("json", args.json, folder=False)
    out = check_output("out", args.out, folder=True)
    if args.data:
        if args.generate is not None:
            raise ValueError(f"--generate: {args.generate} given with --data {args.data!r}; give one of them")
        data = Path(args.data)
    else:
        if args.generate is None:
            raise ValueError("evaluate perception: give --data DIR or --generate N (with --seed S)")
        from cuav_env.dataset.config import DatasetConfig
        from cuav_env.dataset.generator import generate
        from perception.checkpoints import checkpoint_meta

        for name, path, kind in (("--weights-payload", args.weights_payload or default_payload(), "payload"),
                                 ("--weights-distance", args.weights_distance or DEFAULT_DISTANCE, "distance")):
            used = training_seeds(checkpoint_meta(Path(path), kind))
            if args.seed in used:  # a test set must be new to the models
                raise ValueError(f"--seed: {args.seed} generated data the {kind} model ({name} {str(path)!r}) was "
                                 f"trained on (its training seeds: {sorted(used)}); choose another")
        data = out / f"data_seed{args.seed}"
        generate(DatasetConfig.from_dict({"frames": args.generate, "seed": args.seed}), data, workers=args.workers)
    baseline = None if (args.baseline or "").lower() == "none" else Path(args.baseline or DEFAULT_BASELINE)
    if baseline is not None and not baseline.is_file():
        raise ValueError(f"--baseline: {str(baseline)!r} does not exist; give a published-CNN checkpoint "
                         f"(cuav train distance --arch published) or 'none'")
    result = evaluate_perception(data, out, Path(args.weights_payload or default_payload()),
                                 Path(args.weights_distance or DEFAULT_DISTANCE), baseline)
    result["command"] = command_line(args)
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
    for line in summary_lines(result):
        print(line)
    d = result["distance"]
    if "detector_boxes" in d.get("aim", {}):
        a = d["aim"]["detector_boxes"]
        print(f"aim point (detector-like boxes): RMS {a['aim_rmse_deg_u']:.3f} deg az / "
              f"{a['aim_rmse_deg_v']:.3f} deg el; "
              f"box centre {a['centre_rmse_deg_u']:.3f} / {a['centre_rmse_deg_v']:.3f} deg")
    print(f"wrote {args.json}, {out}/confusion.png, {out}/distance.png")
    return 0


def add_weights_arguments(parser: argparse.ArgumentParser) -> None:
    """``--weights-payload`` / ``--weights-distance``: checkpoints to use instead of the shipped ones."""
    parser.add_argument("--weights-payload", help="payload checkpoint (default: the shipped one)")
    parser.add_argument("--weights-distance", help="distance checkpoint (default: the shipped one)")


def add_evaluate_perception(evaluations: argparse._SubParsersAction) -> None:
    """``cuav evaluate perception`` (joins the ``evaluate`` sub-commands)."""
    ev = evaluations.add_parser("perception", help="payload accuracy and distance errors by slice; JSON + PNGs")
    ev.add_argument("--json", required=True, help="write the results here")
    ev.add_argument("--out", default="runs/evaluate_perception", help="folder for the figures")
    ev.add_argument("--data", help="dataset folder to evaluate on")
    ev.add_argument("--generate", type=int, help="or generate a fresh test set of N frames ...")
    ev.add_argument("--seed", type=int, default=2, help="... with this seed (never one used for training)")
    ev.add_argument("--workers", type=int, default=1, help="... in this many processes (the same frames)")
    add_weights_arguments(ev)
    ev.add_argument("--baseline", help="published-CNN checkpoint to compare with, or 'none' (default: the shipped "
                                       "one, perception/weights/published_distance.pt, trained on the 24k-frame "
                                       "seed-1 set; its card is published_distance.md)")
    ev.set_defaults(func=_cmd_evaluate)
