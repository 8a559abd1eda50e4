"""Inference speed of the learned models on the CPU: per crop on one core, and batched.

Each figure is the *median* over the timed calls: on a shared machine other processes stall a
few calls by milliseconds, which moves a mean far more than the model's own cost."""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
import torch

from perception.distance.models import DistanceNet
from perception.inputs import geometry_tensor
from perception.payload.models import PayloadNet


def _time(fn, repeats: int) -> float:
    """Median seconds per call of ``fn`` over ``repeats`` calls, after two warm-up calls."""
    fn()
    fn()
    times = np.empty(repeats)
    for k in range(repeats):
        t0 = time.perf_counter()
        fn()
        times[k] = time.perf_counter() - t0
    return float(np.median(times))


@contextmanager
def _torch_threads(threads: int) -> Iterator[None]:
    previous = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        yield
    finally:
        torch.set_num_threads(previous)


def payload_ms_per_crop(payload: PayloadNet, repeats: int = 200, threads: int = 1) -> float:
    """Milliseconds per single crop of the payload classifier alone (its input size)."""
    s = payload.cfg.input_size
    x = torch.rand(1, 3, s, s)
    with _torch_threads(threads), torch.no_grad():
        return 1e3 * _time(lambda: payload.prob_loaded(x), repeats)


def inference_speed(payload: PayloadNet, distance: DistanceNet, repeats: int = 200, batch: int = 32,
                    threads: int = 1) -> dict[str, Any]:
    """Milliseconds per crop for each model alone, both together, and in batches of ``batch``."""
    with _torch_threads(threads):
        sp, sd = payload.cfg.input_size, distance.cfg.input_size
        xd1 = torch.rand(1, 3, sd, sd)
        g1 = geometry_tensor([(950.0, 535.0, 970.0, 545.0)], [1104.0], [1920.0], [1080.0])  # a 20 x 10 px box
        xpb, xdb, gb = torch.rand(batch, 3, sp, sp), torch.rand(batch, 3, sd, sd), g1.repeat(batch, 1)
        t_p = payload_ms_per_crop(payload, repeats, threads) / 1e3
        with torch.no_grad():
            t_d = _time(lambda: distance(xd1, g1), repeats)
            t_pb = _time(lambda: payload.prob_loaded(xpb), max(5, repeats // batch))
            t_db = _time(lambda: distance(xdb, gb), max(5, repeats // batch))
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
