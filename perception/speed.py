"""Inference speed of the learned models on the CPU: per crop on one core, and batched.

Each figure is the *median* over the timed calls: on a shared machine other processes stall a
few calls by milliseconds, which moves a mean far more than the model's own cost.

Both paths are timed in the same run: the frozen graphs the env runs (:mod:`perception.frozen`)
and the eager modules, so their ratio is measured under the same load."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Iterator
from contextlib import contextmanager
from functools import partial
from typing import Any

import numpy as np
import torch

from perception.distance.ensemble import RangeNet
from perception.frozen import freeze_distance, freeze_payload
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


def architecture_parameters(payload: PayloadNet) -> int:
    """Weights of ``payload``'s architecture (an int8 net's packed weights are not parameters: its
    float architecture's are counted)."""
    if payload.cfg.quantize == "none":
        return sum(p.numel() for p in payload.parameters())
    return sum(p.numel() for p in PayloadNet(dataclasses.replace(payload.cfg, quantize="none")).parameters())


def payload_ms_per_crop(payload: PayloadNet, repeats: int = 200, threads: int = 1, frozen: bool = False) -> float:
    """Milliseconds per single crop of the payload classifier alone (its input size); ``frozen``
    times its frozen graph instead of the eager module."""
    s = payload.cfg.input_size
    x = torch.rand(1, 3, s, s)
    fn = freeze_payload(payload) if frozen else payload.prob_loaded
    with _torch_threads(threads), torch.no_grad():
        return 1e3 * _time(lambda: fn(x), repeats)


def inference_speed(payload: PayloadNet, distance: RangeNet, repeats: int = 200, batch: int = 32,
                    threads: int = 1) -> dict[str, Any]:
    """Milliseconds per crop for each model alone, both together, and in batches of ``batch``:
    the frozen graphs the env runs (plain keys) and the eager modules (``_eager`` keys)."""
    out: dict[str, Any] = {"threads": threads}
    with _torch_threads(threads):
        sp, sd = payload.cfg.input_size, distance.cfg.input_size
        xp1, xd1 = torch.rand(1, 3, sp, sp), torch.rand(1, 3, sd, sd)
        g1 = geometry_tensor([(950.0, 535.0, 970.0, 545.0)], [1104.0], [1920.0], [1080.0])  # a 20 x 10 px box
        xpb, xdb, gb = torch.rand(batch, 3, sp, sp), torch.rand(batch, 3, sd, sd), g1.repeat(batch, 1)
        paths = {"": (freeze_payload(payload), freeze_distance(distance)),
                 "_eager": (payload.prob_loaded, distance.forward_all)}
        for suffix, (p_fn, d_fn) in paths.items():
            with torch.no_grad():
                t_p = _time(partial(p_fn, xp1), repeats)
                t_d = _time(partial(d_fn, xd1, g1), repeats)
                t_pb = _time(partial(p_fn, xpb), max(5, repeats // batch))
                t_db = _time(partial(d_fn, xdb, gb), max(5, repeats // batch))
            out.update({f"payload_ms_per_crop{suffix}": 1e3 * t_p, f"distance_ms_per_crop{suffix}": 1e3 * t_d,
                        f"both_ms_per_crop{suffix}": 1e3 * (t_p + t_d),
                        f"payload_ms_per_crop_batch{batch}{suffix}": 1e3 * t_pb / batch,
                        f"distance_ms_per_crop_batch{batch}{suffix}": 1e3 * t_db / batch})
    return {
        **out,
        "parameters": {"payload": architecture_parameters(payload),
                       "distance": sum(p.numel() for p in distance.parameters())},
    }
