"""How well each model fits the scenes it was trained on, against held-out scenes of the same set.

``--data`` is one of the folders a checkpoint was trained on. The script rebuilds that folder's
train / val / test split by sequence exactly as training did (its place among the joined folders
shifts its sequence ids; the split's fractions and seed come from the checkpoint) and measures
the model on each split: payload accuracy (all, >= 12 px, per drone type at >= 12 px) and distance
RMSE and relative RMSE at >= / < 12 px. A large train / held-out gap means the model recognises
training scenes rather than generalising (README, "what limits them").

    python scripts/fit_gap.py --data runs/perception_v10/data_train --json runs/perception_v12/fit_gap.json

The folder is found among the checkpoint's training folders by path, or else by its generator
configuration: a set regenerated elsewhere with the same command is taken for the same set, which
holds where the generator has not changed since (the seed-1 set generated again reproduced its
rows exactly; check a regenerated set's frame count against the one recorded for the training).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
import torch

from perception.checkpoints import checkpoint_meta, load_distance, load_payload
from perception.data import SEQUENCE_STRIDE, CropSet, load_crops, split_by_sequence
from perception.evaluate import distance_metrics, payload_metrics, predict_distance, predict_payload
from perception.learned import DEFAULT_DISTANCE, DEFAULT_PAYLOAD

SPLITS = ("train", "val", "test")


def folder_index(meta: dict[str, Any], folder: Path) -> int:
    """Position of ``folder`` among the checkpoint's training folders (by path, else by generator config)."""
    trained = str(meta.get("data", "")).split()
    if str(folder) in trained:
        return trained.index(str(folder))
    info = folder / "dataset.json"
    config = json.loads(info.read_text()).get("config", {}) if info.is_file() else {}
    infos = meta.get("data_info_all") or ({trained[0]: meta.get("data_info", {})} if trained else {})
    for k, name in enumerate(trained):
        known = infos.get(name, {})
        if config and known and all(config[key] == known[key] for key in known.keys() & config.keys()):
            return k
    raise ValueError(f"--data: {str(folder)!r} is not among the folders this checkpoint was trained on "
                     f"({', '.join(trained) or 'none recorded'}), by path or by generator configuration")


def split_of(data: CropSet, meta: dict[str, Any], index: int) -> dict[str, np.ndarray]:
    """The training run's train / val / test indices into ``data`` (the ``index``-th joined folder)."""
    train_cfg = meta.get("train_config", {})
    shifted = [{"sequence": r["sequence"] + index * SEQUENCE_STRIDE} for r in data.rows]
    parts = split_by_sequence(shifted, tuple(train_cfg.get("split", (0.7, 0.15, 0.15))), int(train_cfg.get("seed", 0)))
    return {name: np.asarray(p, dtype=int) for name, p in zip(SPLITS, parts, strict=True)}


def payload_fit(prob: np.ndarray, data: CropSet, splits: dict[str, np.ndarray]) -> dict[str, Any]:
    """Loaded/unloaded accuracy per split (:func:`payload_metrics`): all, >= 12 px, and per drone type at >= 12 px."""
    width = data.box_width()
    out = {}
    for name, idx in splits.items():
        big = idx[width[idx] >= 12]
        m = payload_metrics(prob[idx], data.subset(idx)) if len(idx) else {}
        out[name] = {"n": int(len(idx)), "accuracy": m.get("accuracy"), "n_ge12px": int(len(big)),
                     "accuracy_ge12px": m.get("accuracy_ge12px"),
                     "accuracy_ge12px_by_model": payload_metrics(prob[big], data.subset(big))["accuracy_by_model"]
                     if len(big) else {}}
    return out


def distance_fit(pred: np.ndarray, data: CropSet, splits: dict[str, np.ndarray]) -> dict[str, Any]:
    """RMSE and relative RMSE at >= / < 12 px per split."""
    out = {}
    for name, idx in splits.items():
        m = distance_metrics(pred[idx], data.subset(idx)) if len(idx) else {}
        out[name] = {"n": int(len(idx)), **{k: m.get(k) for k in ("rmse_m", "rel_rmse_ge12px", "rel_rmse_lt12px")}}
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", required=True, help="a dataset folder the checkpoints were trained on")
    ap.add_argument("--weights-payload", default=str(DEFAULT_PAYLOAD), help="payload checkpoint, or 'none'")
    ap.add_argument("--weights-distance", default=str(DEFAULT_DISTANCE), help="distance checkpoint, or 'none'")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--json", required=True)
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    folder = Path(args.data)
    data = load_crops(folder)
    result: dict[str, Any] = {"command": "python scripts/fit_gap.py " + " ".join(argv if argv is not None
                                                                                else sys.argv[1:])}
    for kind, path in (("payload", args.weights_payload), ("distance", args.weights_distance)):
        if path.lower() == "none":
            continue
        meta = checkpoint_meta(Path(path), kind)
        if meta.get("members"):
            raise ValueError(f"weights: {path!r} is an ensemble; its members were trained on different splits "
                             f"(seeds {meta.get('seed')}), so measure each member's checkpoint instead")
        index = folder_index(meta, folder)
        splits = split_of(data, meta, index)
        if kind == "payload":
            fit = payload_fit(predict_payload(load_payload(Path(path)), data), data, splits)
            line = "  ".join(f"{s} {fit[s]['accuracy_ge12px']:.3f}" for s in SPLITS if fit[s]["n_ge12px"])
            print(f"payload accuracy >= 12 px: {line}")
        else:
            fit = distance_fit(predict_distance(load_distance(Path(path)), data)[0], data, splits)
            line = "  ".join(f"{s} {fit[s]['rel_rmse_ge12px']:.3f}" for s in SPLITS
                             if fit[s].get("rel_rmse_ge12px") is not None)
            print(f"distance relative RMSE >= 12 px: {line}")
        result[kind] = {"weights": path, "folder_index": index, "splits": fit}
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
