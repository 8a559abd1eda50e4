"""Inference speed of the learned models on the CPU: per crop on one core, and batched."""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import torch

from perception.distance.models import DistanceNet
from perception.payload.models import PayloadNet


def _time(fn, repeats: int) -> float:
    fn()  # warm-up
    fn()
    t0 = time.perf_counter()
    for _ in range(repeats):
        fn()
    return (time.perf_counter() - t0) / repeats


def inference_speed(payload: PayloadNet, distance: DistanceNet, repeats: int = 200, batch: int = 32,
                    threads: int = 1) -> dict[str, Any]:
    """Milliseconds per crop for each model alone, both together, and in batches of ``batch``."""
    previous = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        sp, sd = payload.cfg.input_size, distance.cfg.input_size
        xp1, xd1 = torch.rand(1, 3, sp, sp), torch.rand(1, 3, sd, sd)
        g1 = torch.tensor([[np.log(1104 / 20), np.log(1104 / 10), 0.5, 0.0, 0.0]], dtype=torch.float32)
        xpb, xdb, gb = torch.rand(batch, 3, sp, sp), torch.rand(batch, 3, sd, sd), g1.repeat(batch, 1)
        with torch.no_grad():
            t_p = _time(lambda: payload.prob_loaded(xp1), repeats)
            t_d = _time(lambda: distance(xd1, g1), repeats)
            t_pb = _time(lambda: payload.prob_loaded(xpb), max(5, repeats // batch))
            t_db = _time(lambda: distance(xdb, gb), max(5, repeats // batch))
    finally:
        torch.set_num_threads(previous)
    return {
        "threads": threads,
        "payload_ms_per_crop": 1e3 * t_p,
        "distance_ms_per_crop": 1e3 * t_d,
        "both_ms_per_crop": 1e3 * (t_p + t_d),
        f"payload_ms_per_crop_batch{batch}": 1e3 * t_pb / batch,
        f"distance_ms_per_crop_batch{batch}": 1e3 * t_db / batch,
        "parameters": {"payload": sum(p.numel() for p in payload.parameters()),
                       "distance": sum(p.numel() for p in distance.parameters())},
    }
