"""Intervals over resampled sequences (perception.bootstrap)."""

import numpy as np
import pytest

from perception.bootstrap import sequence_interval


def test_interval_resamples_whole_sequences():
    # 40 sequences of 8 frames; one frame value per sequence, shared by its frames (near copies)
    rng = np.random.default_rng(0)
    per_seq = rng.normal(1.0, 0.5, 40)
    rows = [{"sequence": s} for s in range(40) for _ in range(8)]
    values = np.repeat(per_seq, 8)
    every = np.ones(len(rows), bool)
    lo, hi = sequence_interval(rows, values, every)
    assert lo < values.mean() < hi
    # the width is that of 40 independent draws, not of 320: frames of a sequence are not new evidence
    se = per_seq.std(ddof=1) / np.sqrt(40)
    assert hi - lo == pytest.approx(2 * 1.645 * se, rel=0.2)
    assert sequence_interval(rows, values, every) == [lo, hi]  # deterministic with its seed
    # an RMS: the root of the mean of squares; the mask picks the samples
    sq = values**2
    lo_r, hi_r = sequence_interval(rows, sq, every, root=True)
    assert lo_r < np.sqrt(sq.mean()) < hi_r
    half = np.array([r["sequence"] < 20 for r in rows])
    lo_h, hi_h = sequence_interval(rows, values, half)
    assert lo_h < values[half].mean() < hi_h and hi_h - lo_h > hi - lo  # half the sequences: wider
    one = np.array([r["sequence"] == 3 for r in rows])
    assert sequence_interval(rows, values, one) is None  # one sequence: no interval
