"""Payload belief of a track: the log-odds sum ``L <- λ·L + logit(p)`` of the classifier outputs on
its crops, with forgetting factor λ, reported as ``sigmoid(L)`` (0.5 before any output)."""

from __future__ import annotations

import math

_P_CLIP = 1e-3


def logit(p: float) -> float:
    """log(p / (1 - p)) with ``p`` clipped to [1e-3, 1 - 1e-3]."""
    p = min(max(float(p), _P_CLIP), 1.0 - _P_CLIP)
    return math.log(p / (1.0 - p))


def fuse_payload(logodds: float, p: float, forgetting: float) -> float:
    """The log-odds after one more classifier output ``p`` = P(loaded): ``forgetting * logodds + logit(p)``."""
    return forgetting * logodds + logit(p)


def payload_probability(logodds: float) -> float:
    """P(loaded) from the accumulated log-odds (the logistic function, overflow-safe)."""
    return 1.0 / (1.0 + math.exp(-max(min(logodds, 700.0), -700.0)))
