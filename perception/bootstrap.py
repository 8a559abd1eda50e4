"""Confidence intervals by resampling whole sequences.

Neighbouring frames of a sequence are near copies, so their errors are not independent: a test
set's ≥ 12 px figures rest on a few hundred sequences, and one badly ranged sequence of 8 frames
moves them by a point. Resampling sequences (not frames) with replacement gives an interval that
says how much of a difference between two models or two test sets is noise.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

N_RESAMPLES = 2000
LEVEL = 0.90


def sequence_interval(rows: Sequence[dict[str, Any]], values: np.ndarray, mask: np.ndarray, *, root: bool = False,
                      seed: int = 0, resamples: int = N_RESAMPLES, level: float = LEVEL) -> list[float] | None:
    """The ``level`` interval of mean(values[mask]) (its square root with ``root``: an RMS) over
    resamples of the sequences in ``mask`` (``row["sequence"]``); None with fewer than 2 sequences.
    Deterministic with ``seed``."""
    seq = np.array([r["sequence"] for r in rows])[mask]
    v = np.asarray(values, dtype=np.float64)[mask]
    ids, inverse = np.unique(seq, return_inverse=True)
    if len(ids) < 2:
        return None
    sums = np.bincount(inverse, weights=v, minlength=len(ids))
    counts = np.bincount(inverse, minlength=len(ids)).astype(np.float64)
    draws = np.random.default_rng(seed).multinomial(len(ids), np.full(len(ids), 1.0 / len(ids)), size=resamples)
    stat = (draws @ sums) / (draws @ counts)
    if root:
        stat = np.sqrt(stat)
    tail = 50.0 * (1.0 - level)
    lo, hi = np.percentile(stat, [tail, 100.0 - tail])
    return [float(lo), float(hi)]
