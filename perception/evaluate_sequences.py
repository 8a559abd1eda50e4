"""The payload decision of a track, not of one frame: the pipeline's log-odds belief
(:mod:`perception.pipeline.payload_belief`) run over each test sequence's frames in order.

Neighbouring frames of a sequence are near copies, so this shows how far fusing them helps when
their errors are correlated; it is the metric a user acting on the track's belief sees.
"""

from __future__ import annotations

from collections import defaultdict
from typing import Any

import numpy as np

from perception.data import CropSet
from perception.pipeline.config import PerceptionConfig
from perception.pipeline.payload_belief import fuse_payload, payload_probability


def sequence_payload_metrics(prob: np.ndarray, data: CropSet,
                             forgetting: float = PerceptionConfig().payload_forgetting) -> dict[str, Any]:
    """Accuracy of the fused belief after each frame count k (sequences with at least k frames), over all
    sequences and over those whose boxes are all >= 12 px wide; ``per_frame`` is the single-frame
    accuracy on the same frames, for comparison."""
    if len(prob) != len(data):
        raise ValueError(f"prob: {len(prob)} values for {len(data)} samples; expected one per sample")
    frames: dict[Any, list[int]] = defaultdict(list)
    for i, r in enumerate(data.rows):
        frames[r["sequence"]].append(i)
    width = data.box_width()
    hits: dict[str, dict[int, list[bool]]] = {"all": defaultdict(list), "ge12px": defaultdict(list)}
    single: dict[str, list[bool]] = {"all": [], "ge12px": []}
    for idx in frames.values():
        idx.sort(key=lambda i: data.rows[i].get("frame", 0))
        truth = bool(data.rows[idx[0]]["loaded"])
        groups = ["all"] + (["ge12px"] if (width[idx] >= 12).all() else [])
        belief = 0.0
        for k, i in enumerate(idx, start=1):
            belief = fuse_payload(belief, float(prob[i]), forgetting)
            for g in groups:
                hits[g][k].append((payload_probability(belief) >= 0.5) == truth)
                single[g].append((prob[i] >= 0.5) == truth)
    return {
        "forgetting": forgetting,
        **{g: {"by_frames": {str(k): {"accuracy": float(np.mean(v)), "sequences": len(v)}
                             for k, v in sorted(hits[g].items())},
               "per_frame": float(np.mean(single[g])) if single[g] else None,
               "sequences": len(hits[g][1])} for g in hits},
    }
