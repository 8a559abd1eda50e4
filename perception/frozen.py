"""Frozen inference graphs of the learned models: the same outputs in less time per crop.

With one small crop per call the eager models spend most of their time in Python's
per-module dispatch, not in arithmetic (MobileNetV3 has ~150 modules). Tracing a net once
and freezing it (batch norm folded into the convolutions, the graph run without the
interpreter) cuts that overhead: about 1.7x less time per crop for the payload classifier on
one core (``cuav evaluate speed`` measures both paths in one run).

Why TorchScript: ``torch.compile`` reaches about the same speed but needs a C++ compiler on
the user's machine and ~45 s of compilation per model at start-up. TorchScript is deprecated
upstream but works in the pinned torch; its deprecation warnings are silenced here only, and
``frozen=False`` on the learned wrappers keeps the eager path.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable

import torch
from torch import nn

from perception.distance.ensemble import RangeNet
from perception.inputs import geometry_tensor
from perception.payload.models import PayloadNet

FrozenPayload = Callable[[torch.Tensor], torch.Tensor]
FrozenDistance = Callable[[torch.Tensor, torch.Tensor], tuple[torch.Tensor, torch.Tensor, torch.Tensor | None]]


class _ProbLoaded(nn.Module):
    def __init__(self, net: PayloadNet):
        super().__init__()
        self.net = net

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net.prob_loaded(x)


class _DistanceHeads(nn.Module):
    # a traced graph cannot return None: a net without an aim head returns an (N, 0) tensor
    def __init__(self, net: RangeNet):
        super().__init__()
        self.net = net

    def forward(self, x: torch.Tensor, geom: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        out = self.net.forward_all(x, geom)
        aim = out.aim if out.aim is not None else x.new_zeros((x.shape[0], 0))
        return out.mu, out.log_var, aim


def _freeze(module: nn.Module, example: tuple[torch.Tensor, ...]) -> torch.jit.ScriptModule:
    with warnings.catch_warnings(), torch.no_grad():
        warnings.filterwarnings("ignore", category=FutureWarning, module=r"torch\.jit")
        warnings.filterwarnings("ignore", category=DeprecationWarning, module=r"torch\.jit")
        # the tracer flags Python branches on output widths; those are fixed by the architecture
        warnings.filterwarnings("ignore", category=torch.jit.TracerWarning)
        # batch 2, not 1: a trace at batch 1 may specialise shapes that later batches do not have
        return torch.jit.freeze(torch.jit.trace(module.eval(), example, check_trace=False))


def freeze_payload(net: PayloadNet) -> FrozenPayload:
    """``x (N, 3, S, S) in [0, 1] -> P(loaded) (N,)``, equal to ``net.prob_loaded`` up to rounding."""
    s = net.cfg.input_size
    graph = _freeze(_ProbLoaded(net), (torch.rand(2, 3, s, s),))

    def prob_loaded(x: torch.Tensor) -> torch.Tensor:
        with torch.no_grad():
            return graph(x)
    return prob_loaded


def freeze_distance(net: RangeNet) -> FrozenDistance:
    """``(x, geom) -> (mu, log_var, aim or None)``, equal to ``net.forward_all`` up to rounding."""
    s = net.cfg.input_size
    geom = geometry_tensor([(950.0, 535.0, 970.0, 545.0), (900.0, 500.0, 960.0, 540.0)], [1104.0] * 2,
                           [1920.0] * 2, [1080.0] * 2)
    graph = _freeze(_DistanceHeads(net), (torch.rand(2, 3, s, s), geom))
    has_aim = net.has_aim

    def heads(x: torch.Tensor, g: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None]:
        with torch.no_grad():
            mu, log_var, aim = graph(x, g)
        return mu, log_var, aim if has_aim else None
    return heads
