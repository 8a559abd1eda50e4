"""Evaluation of the learned perception: metrics by slice, the published error table, figures.

Works on any :class:`~perception.data.CropSet` (simulated or real). Every metric is also
reported against box width, where the information limit of small targets shows.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch

from perception.bootstrap import sequence_interval
from perception.data import CropSet
from perception.distance.calibration import coverage, log_range_nll
from perception.distance.classical import ClassicalDistance, ClassicalDistanceConfig
from perception.distance.ensemble import RangeNet
from perception.distance.models import DistanceNet, PublishedDistanceCNN
from perception.inputs import (
    aim_from_offsets,
    geometry_tensor,
    images_to_tensor,
    payload_patch,
    published_patch,
    ranging_patch,
)
from perception.payload.models import PayloadNet

WIDTH_BINS = (0.0, 4.0, 8.0, 12.0, 20.0, 40.0, 80.0, 1e9)
PAYLOAD_PX_BINS = (0.0, 2.0, 3.0, 4.0, 6.0, 10.0, 1e9)
# the longest side of the payload the dataset generator attaches (7.8 x 9 x 15 cm); a row's own
# ``payload_size_m`` wins. The classifier's information limit is the payload's size in pixels, not the box's:
# a 12 px Inspire is ~80 m away, where the payload is ~2 px.
PAYLOAD_SIZE_M = 0.15
# bins of the payload's visible pixel *count* (manifest ``payload_visible_pixels``: pixels where the payload
# is the first surface); under PAYLOAD_SEEN_PX (a 2 x 2 px patch) a loaded target shows next to nothing of it
PAYLOAD_VISIBLE_BINS = (0.0, 1.0, 4.0, 16.0, 64.0, 1e9)
PAYLOAD_SEEN_PX = 4


def _batches(n: int, size: int) -> list[slice]:
    return [slice(k, min(n, k + size)) for k in range(0, n, size)]


Boxes = Sequence[tuple[float, float, float, float]]


def _boxes_in_crops(data: CropSet, boxes: Boxes | None) -> list[tuple[float, float, float, float]]:
    """Each sample's box in its crop's pixels: its exact box, or ``boxes[i]`` (full-frame pixels)."""
    if boxes is None:
        return [data.box_in_crop(i) for i in range(len(data))]
    return [(b[0] - r["crop_x0"], b[1] - r["crop_y0"], b[2] - r["crop_x0"], b[3] - r["crop_y0"])
            for b, r in zip(boxes, data.rows, strict=True)]


def predict_payload_classes(model: PayloadNet, data: CropSet, batch: int = 256, boxes: Boxes | None = None
                            ) -> np.ndarray:
    """(N, num_classes) calibrated class probabilities per sample, for full-frame ``boxes``
    (default: each row's exact box)."""
    in_crop = _boxes_in_crops(data, boxes)
    out = []
    with torch.no_grad():
        for s in _batches(len(data), batch):
            patches = [payload_patch(data.images[i], in_crop[i], model.cfg) for i in range(s.start, s.stop)]
            out.append(model.probabilities(images_to_tensor(patches)).numpy())
    return np.concatenate(out)


def prob_loaded_from_classes(probs: np.ndarray) -> np.ndarray:
    """P(loaded) from (N, 2 or 3) class probabilities: the loaded class, or attached + hanging."""
    return probs[:, 1] if probs.shape[1] == 2 else probs[:, 1:].sum(axis=1)


def predict_payload(model: PayloadNet, data: CropSet, batch: int = 256, boxes: Boxes | None = None) -> np.ndarray:
    """P(loaded) per sample (calibrated), for full-frame ``boxes`` (default: each row's exact box)."""
    return prob_loaded_from_classes(predict_payload_classes(model, data, batch, boxes))


def three_way_metrics(probs: np.ndarray, data: CropSet) -> dict[str, Any]:
    """Accuracy and 3 x 3 confusion matrix (none / attached / hanging) of a three-way head's argmax."""
    labels = ["none", "attached", "hanging"]
    if probs.ndim != 2 or probs.shape[1] != 3:
        raise ValueError(f"probs: shape {probs.shape} is not allowed; expected (N, 3) from a three-way head")
    y = np.array([labels.index(r["payload"]) for r in data.rows])
    pred = probs.argmax(axis=1)
    m = np.zeros((3, 3), dtype=int)
    np.add.at(m, (y, pred), 1)
    return {"accuracy": float((pred == y).mean()), "confusion": {"labels": labels, "matrix": m.tolist()}}


def forward_distance(model: RangeNet, data: CropSet, boxes: Boxes | None = None, batch: int = 256,
                     mirrored: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Distance and sigma (m) per sample, and the aim pixels (N, 2) when the net has an aim head
    (else None), for full-frame ``boxes`` (default: each row's exact box). ``mirrored``: of each
    scene mirrored left-right (the crop, the box's offset from the principal point, and the aim
    point mirrored back into the frame as it is): what test-time mirror averaging would add."""
    if boxes is None:
        boxes = [(r["box_x0"], r["box_y0"], r["box_x1"], r["box_y1"]) for r in data.rows]
    in_crops = _boxes_in_crops(data, boxes)
    ds, ss, aims = [], [], []
    with torch.no_grad():
        for s in _batches(len(data), batch):
            rows, full = data.rows[s], boxes[s]
            patches, crop_fx = zip(*(ranging_patch(data.images[s.start + k], box, rows[k]["fx"], model)
                                     for k, box in enumerate(in_crops[s])), strict=True)
            x = images_to_tensor(patches)
            g = geometry_tensor(full, [r["fx"] for r in rows], [r["image_width"] for r in rows],
                                [r["image_height"] for r in rows], crop_fx)
            if mirrored:  # the u offset is the only geometry input that changes sign (the gaps take the nearer edge)
                x, g = torch.flip(x, dims=[3]), g.clone()
                g[:, 3] = -g[:, 3]
            out = model.forward_all(x, g)
            d, sigma = DistanceNet.to_metres(out.mu, out.log_var)
            ds.append(d.numpy())
            ss.append(sigma.numpy())
            if out.aim is not None:
                offsets = out.aim.numpy().copy()
                if mirrored:
                    offsets[:, 0] = -offsets[:, 0]
                aims.append(aim_from_offsets(full, offsets))
    return np.concatenate(ds), np.concatenate(ss), np.concatenate(aims) if aims else None


def predict_distance(model: RangeNet, data: CropSet, batch: int = 256) -> tuple[np.ndarray, np.ndarray]:
    """Distance and sigma (m) per sample."""
    d, sigma, _ = forward_distance(model, data, batch=batch)
    return d, sigma


def predict_published(model: PublishedDistanceCNN, data: CropSet, batch: int = 256) -> np.ndarray:
    out = []
    with torch.no_grad():
        for s in _batches(len(data), batch):
            idx = range(s.start, s.stop)
            boxes = [data.box_in_crop(i) for i in idx]
            x = images_to_tensor([published_patch(data.images[i], b) for i, b in zip(idx, boxes, strict=True)])
            wh = torch.tensor([[b[2] - b[0], b[3] - b[1]] for b in boxes], dtype=torch.float32)
            out.append(model(x, wh).numpy())
    return np.concatenate(out)


def predict_classical(data: CropSet, config: ClassicalDistanceConfig | None = None) -> np.ndarray:
    """The focal-length method with the default assumed width (the type is unknown)."""
    from perception.camera_model import Intrinsics
    from perception.types import Detection

    method = ClassicalDistance(config)
    out = []
    for r in data.rows:
        k = Intrinsics(width=r["image_width"], height=r["image_height"], fx=r["fx"], fy=r["fx"],
                       cx=r["image_width"] / 2, cy=r["image_height"] / 2)
        det = Detection((r["box_x0"], r["box_y0"], r["box_x1"], r["box_y1"]), 1.0, 0.0)
        out.append(method.estimate(det, None, k)[0])
    return np.asarray(out, dtype=float)


def bin_label(edges: Sequence[float], k: int, unit: str) -> str:
    """The label of bin k of ``edges`` ("4-8 px"; the last, open bin ">=80 px")."""
    hi = edges[k + 1]
    return f"{edges[k]:g}-{hi:g}{unit}" if hi < 1e8 else f">={edges[k]:g}{unit}"


def _by_pair(rows: Sequence[dict[str, Any]], correct: np.ndarray, mask: np.ndarray, a: str, b: str
             ) -> dict[str, dict[str, float]]:
    """Accuracy and count per (``a``, ``b``) value pair among the rows in ``mask``, keyed "a_value/b_value"
    (e.g. an attached payload seen from above sits behind the body)."""
    groups: dict[str, list[bool]] = defaultdict(list)
    for r, c, m in zip(rows, correct, mask, strict=True):
        if m:
            groups[f"{r.get(a)}/{r.get(b)}"].append(bool(c))
    return {k: {"accuracy": float(np.mean(v)), "n": len(v)} for k, v in sorted(groups.items())}


def payload_metrics(prob: np.ndarray, data: CropSet, threshold: float = 0.5) -> dict[str, Any]:
    """Accuracy overall and by slice, confusion matrix, calibration error."""
    y = np.array([r["loaded"] for r in data.rows])
    pred = (prob >= threshold).astype(int)
    correct = pred == y
    width = data.box_width()
    dist = np.array([r["distance_m"] for r in data.rows])

    def by(key: str) -> dict[str, float]:
        groups: dict[str, list[bool]] = defaultdict(list)
        for r, c in zip(data.rows, correct, strict=True):
            groups[str(r.get(key))].append(bool(c))
        return {k: float(np.mean(v)) for k, v in sorted(groups.items())}

    def binned(values: np.ndarray, edges: Sequence[float], unit: str, within: np.ndarray | None = None
               ) -> dict[str, dict[str, float]]:
        out = {}
        for k in range(len(edges) - 1):
            m = (values >= edges[k]) & (values < edges[k + 1]) & (True if within is None else within)
            if m.any():
                out[bin_label(edges, k, unit)] = {"accuracy": float(correct[m].mean()), "n": int(m.sum())}
        return out

    in_range = (dist >= 20) & (dist <= 100)
    payload_px = np.array([float(r.get("payload_size_m") or PAYLOAD_SIZE_M) * r["fx"] / r["distance_m"]
                           for r in data.rows])  # for an unloaded drone: the size a payload would have there

    def confusion(mask: np.ndarray) -> list[list[int]]:
        m = np.zeros((2, 2), dtype=int)
        for t, p_ in zip(y[mask], pred[mask], strict=True):
            m[t, p_] += 1
        return m.tolist()

    conf = np.asarray(confusion(np.ones_like(y, dtype=bool)))
    slices = {}
    for key in ("model", "payload", "world", "weather"):
        for value in sorted({str(r.get(key)) for r in data.rows}):
            mask = np.array([str(r.get(key)) == value for r in data.rows])
            slices[f"{key}={value}"] = confusion(mask)
    # expected calibration error over 10 bins of confidence
    ece, conf_p = 0.0, np.where(pred == 1, prob, 1 - prob)
    for k in range(10):
        m = (conf_p >= 0.5 + 0.05 * k) & (conf_p < 0.5 + 0.05 * (k + 1) + (1e-9 if k == 9 else 0))
        if m.any():
            ece += m.mean() * abs(correct[m].mean() - conf_p[m].mean())
    seen = {}
    if all(r.get("payload_visible_pixels") is not None for r in data.rows):  # datasets since that column
        shown = np.array([r["payload_visible_pixels"] for r in data.rows], dtype=float)
        loaded, big = y == 1, width >= 12
        visible = ~loaded | (shown >= PAYLOAD_SEEN_PX)
        seen = {
            "accuracy_loaded_by_payload_visible_px": binned(shown, PAYLOAD_VISIBLE_BINS, " px", loaded),
            "accuracy_loaded_ge12px_by_payload_visible_px": binned(shown, PAYLOAD_VISIBLE_BINS, " px", loaded & big),
            "accuracy_ge12px_payload_visible": float(correct[big & visible].mean()) if (big & visible).any() else None,
            "share_loaded_ge12px_payload_hidden": float((shown[loaded & big] < PAYLOAD_SEEN_PX).mean())
            if (loaded & big).any() else None,
        }
    return {
        "accuracy": float(correct.mean()),
        "accuracy_20_100m": float(correct[in_range].mean()) if in_range.any() else None,
        "accuracy_ge12px": float(correct[width >= 12].mean()) if (width >= 12).any() else None,
        "accuracy_ge12px_20_100m": float(correct[(width >= 12) & in_range].mean())
        if ((width >= 12) & in_range).any() else None,
        "accuracy_lt12px": float(correct[width < 12].mean()) if (width < 12).any() else None,
        # 90 % intervals over resampled sequences (perception.bootstrap): how much of a difference is noise
        "accuracy_ge12px_ci90": sequence_interval(data.rows, correct, width >= 12),
        "accuracy_20_100m_ci90": sequence_interval(data.rows, correct, in_range),
        "accuracy_by_model": by("model"),
        "accuracy_by_payload": by("payload"),
        "accuracy_by_color": by("payload_color"),
        "accuracy_by_world": by("world"),
        "accuracy_by_weather": by("weather"),
        "accuracy_by_view": by("view"),
        "accuracy_ge12px_by_payload_view": _by_pair(data.rows, correct, width >= 12, "payload", "view"),
        "accuracy_ge12px_by_payload_color": _by_pair(data.rows, correct, width >= 12, "payload", "payload_color"),
        "accuracy_by_distance": binned(dist, (0, 20, 40, 60, 80, 100, 130), " m"),
        "accuracy_by_width": binned(width, WIDTH_BINS, " px"),
        "accuracy_by_payload_px": binned(payload_px, PAYLOAD_PX_BINS, " px"),
        "accuracy_ge12px_by_model_payload": _by_pair(data.rows, correct, width >= 12, "model", "payload"),
        "confusion": {"labels": ["unloaded", "loaded"], "matrix": conf.tolist()},
        "confusion_by_slice": slices,
        "ece": float(ece),
        "n": len(y),
        **seen,
    }


def _percentiles(values: np.ndarray, q: Sequence[int] = (1, 5, 25, 50, 75, 95, 99)) -> dict[str, float]:
    return {f"p{k}": float(v) for k, v in zip(q, np.percentile(values, q), strict=True)}


def distance_metrics(pred: np.ndarray, data: CropSet, sigma: np.ndarray | None = None) -> dict[str, Any]:
    """RMSE, MAE, bias, R^2 overall, per 10 m bin (published table format) and per width bin."""
    true = np.array([r["distance_m"] for r in data.rows])
    width = data.box_width()
    err = pred - true
    rel = err / true
    cut = np.array([bool(r.get("truncated", 0)) for r in data.rows])

    def summary(m: np.ndarray) -> dict[str, float]:
        e = err[m]
        return {"rmse_m": float(np.sqrt(np.mean(e * e))), "mae_m": float(np.mean(np.abs(e))),
                "bias_m": float(np.mean(e)), "std_m": float(np.std(e)),
                "rel_rmse": float(np.sqrt(np.mean(rel[m] ** 2))), "n": int(m.sum())}

    table = []
    for lo in range(0, 130, 10):
        m = (true >= lo) & (true < lo + 10)
        if m.any():
            s = summary(m)
            table.append({"distance_m": f"{lo}-{lo + 10}", "mean_error_m": s["bias_m"], "std_m": s["std_m"],
                          "rmse_m": s["rmse_m"], "n": s["n"]})
    by_width = {}
    for k in range(len(WIDTH_BINS) - 1):
        m = (width >= WIDTH_BINS[k]) & (width < WIDTH_BINS[k + 1])
        if m.any():
            row = by_width[bin_label(WIDTH_BINS, k, " px")] = summary(m)
            if sigma is not None:  # the sigma's calibration differs by width (README, distance)
                row["within_1sigma"] = coverage(true[m], pred[m], sigma[m])
    in_range = (true >= 20) & (true <= 100)

    def rel_rmse(m: np.ndarray) -> float | None:
        return summary(m)["rel_rmse"] if m.any() else None

    by_model = {}  # the relative error per drone type: the smallest airframes carry most of the tail
    models = np.array([str(r["model"]) for r in data.rows])
    for name in sorted(set(models)):
        is_type = models == name
        by_model[name] = {"ge12px": rel_rmse(is_type & (width >= 12)), "lt12px": rel_rmse(is_type & (width < 12)),
                          "n_ge12px": int((is_type & (width >= 12)).sum()), "n": int(is_type.sum())}
    wide = width >= 12
    by_condition: dict[str, dict[str, Any]] = {}  # where the >= 12 px tail sits (the ground behind, from above)
    for field in ("view", "payload", "weather", "world"):
        if not all(field in r for r in data.rows):  # real camera data need not carry the generator's labels
            continue
        values = np.array([str(r[field]) for r in data.rows])
        by_condition[field] = {v: {"rel_rmse": rel_rmse((values == v) & wide), "n": int(((values == v) & wide).sum())}
                               for v in sorted(set(values))}
    ss_res, ss_tot = float(np.sum(err**2)), float(np.sum((true - true.mean()) ** 2))
    out: dict[str, Any] = {
        **summary(np.ones_like(true, dtype=bool)),
        "r2": 1.0 - ss_res / ss_tot if ss_tot > 0 else None,  # None: every true range the same (one sample)
        "rmse_20_100m": summary(in_range)["rmse_m"] if in_range.any() else None,
        "rel_rmse_ge12px": rel_rmse(width >= 12),
        "rel_rmse_lt12px": rel_rmse(width < 12),
        # the targets are stated for 20-100 m; the set spans 5-120 m, and its near boxes are the wide ones
        "rel_rmse_ge12px_20_100m": rel_rmse((width >= 12) & in_range),
        "rel_rmse_lt12px_20_100m": rel_rmse((width < 12) & in_range),
        "rel_rmse_ge12px_ci90": sequence_interval(data.rows, rel**2, width >= 12, root=True),
        "rel_rmse_lt12px_ci90": sequence_interval(data.rows, rel**2, width < 12, root=True),
        # a box cut by the image border no longer measures the drone: the same figures without those
        "rel_rmse_ge12px_whole_box": rel_rmse((width >= 12) & ~cut),
        "rel_rmse_lt12px_whole_box": rel_rmse((width < 12) & ~cut),
        "n_cut_by_border": int(cut.sum()),
        "n_cut_by_border_ge12px": int((cut & wide).sum()),
        # few cut boxes, but a sliver of a drone can be ranged 2x off: their share of the >= 12 px error
        "cut_share_of_sq_rel_error_ge12px": (float(np.sum(rel[cut & wide] ** 2) / np.sum(rel[wide] ** 2))
                                             if np.any(rel[wide] != 0) else None),
        # the RMSE hides the shape: a narrow core and a heavy tail (a drone ranged as another type)
        "rel_error_percentiles": {f">={lo} px": _percentiles(rel[width >= lo]) for lo in (12, 40)
                                  if (width >= lo).any()},
        "rmse_by_bin": {row["distance_m"]: row["rmse_m"] for row in table},
        "error_table": table,
        "by_width": by_width,
        "rel_rmse_by_model": by_model,
        "rel_rmse_ge12px_by": by_condition,
    }
    if sigma is not None:  # calibration of the predicted uncertainty: fraction within 1 sigma (ideal 0.68)
        out["within_1sigma"] = coverage(true, pred, sigma)
        out["within_2sigma"] = coverage(true, pred, sigma, 2.0)  # ideal 0.95: the tails a gate sees
        out["mean_sigma_m"] = float(np.mean(sigma))
        out["nll_log_range"] = log_range_nll(true, pred, sigma)  # a proper score of range and sigma together
    return out
