"""Evaluation of the aim head: where the target's centre of mass images, against the box centre.

The angles the tracker gets come from one pixel per detection. The box centre is biased for
shapes that are not symmetric about the centre of mass (a payload on a tether stretches the
box downwards), and a detector's box is jittered; the aim head sees the crop and corrects
both. Reported in pixels and in degrees (pixels / fx), on the exact boxes and on boxes
jittered like the env's detector model (seeded), overall, by box width and by payload kind.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from perception.data import Augment, CropSet, aim_pixels
from perception.distance.ensemble import RangeNet
from perception.evaluate import WIDTH_BINS, bin_label, forward_distance


def eval_boxes(data: CropSet, jitter_seed: int | None) -> list[tuple[float, float, float, float]]:
    """Full-frame boxes of ``data``: exact (``jitter_seed`` None) or jittered like the detector model."""
    aug, rng = Augment(), np.random.default_rng(jitter_seed if jitter_seed is not None else 0)
    out = []
    for r in data.rows:
        box = (r["box_x0"], r["box_y0"], r["box_x1"], r["box_y1"])
        out.append(tuple(aug.jitter_box(box, rng)) if jitter_seed is not None else box)
    return out


def predict_aim(model: RangeNet, data: CropSet, boxes: list[tuple[float, float, float, float]],
                batch: int = 256) -> np.ndarray:
    """(N, 2) predicted aim pixels for full-frame ``boxes`` (one per row of ``data``)."""
    if not model.has_aim:
        raise ValueError("weights: this distance regressor has no aim head (trained with aim_weight 0)")
    aim = forward_distance(model, data, boxes, batch)[2]
    assert aim is not None
    return aim


def aim_metrics(pred: np.ndarray, boxes: list[tuple[float, float, float, float]], data: CropSet) -> dict[str, Any]:
    """RMS pixel and angle error of the predicted aim point and of the box centre, against the
    true image of the target position."""
    true = aim_pixels(data.rows)
    b = np.asarray(boxes)
    centre = np.stack([0.5 * (b[:, 0] + b[:, 2]), 0.5 * (b[:, 1] + b[:, 3])], axis=1)
    fx = np.array([r["fx"] for r in data.rows])
    width = b[:, 2] - b[:, 0]
    payload = np.array([r["payload"] for r in data.rows])

    def summary(m: np.ndarray) -> dict[str, float]:
        out: dict[str, float] = {"n": int(m.sum())}
        for name, est in (("aim", pred), ("centre", centre)):
            e = est[m] - true[m]
            out[f"{name}_rmse_px_u"] = float(np.sqrt(np.mean(e[:, 0] ** 2)))
            out[f"{name}_rmse_px_v"] = float(np.sqrt(np.mean(e[:, 1] ** 2)))
            ang = np.degrees(e / fx[m, None])
            out[f"{name}_rmse_deg_u"] = float(np.sqrt(np.mean(ang[:, 0] ** 2)))
            out[f"{name}_rmse_deg_v"] = float(np.sqrt(np.mean(ang[:, 1] ** 2)))
            out[f"{name}_bias_px_v"] = float(np.mean(e[:, 1]))
        return out

    res: dict[str, Any] = summary(np.ones(len(data), dtype=bool))
    res["by_width"] = {}
    for k in range(len(WIDTH_BINS) - 1):
        m = (width >= WIDTH_BINS[k]) & (width < WIDTH_BINS[k + 1])
        if m.any():
            res["by_width"][bin_label(WIDTH_BINS, k, " px")] = summary(m)
    res["by_payload"] = {k: summary(payload == k) for k in sorted(set(payload.tolist()))}
    res["note"] = "rmse over rows; deg = px / fx (small-angle); centre = the box centre the tracker used before"
    return res
