"""Deterministic random numbers from hashes (splitmix64) of (seed, stream, frame, index).

Every random value of the effects is a pure function of these integers, never of a generator's
state or of the region being drawn, which is what keeps ROIs equal to crops of the full frame.
"""

from __future__ import annotations

import functools

import numpy as np
from scipy.special import ndtri

# Independent random streams per effect.
STREAM_RAIN, STREAM_SNOW, STREAM_DROPS, STREAM_NOISE = 0x7A11, 0x5A0E, 0xD209, 0x9015E

_MASK64 = (1 << 64) - 1


def _mix_int(x: int) -> int:
    """splitmix64 finaliser on a Python int."""
    x &= _MASK64
    x = ((x ^ (x >> 30)) * 0xBF58476D1CE4E5B9) & _MASK64
    x = ((x ^ (x >> 27)) * 0x94D049BB133111EB) & _MASK64
    return x ^ (x >> 31)


def hash_key(*parts: int) -> int:
    """A well-mixed 64-bit key from integers (seed, stream, frame, ...)."""
    h = 0x9E3779B97F4A7C15
    for p in parts:
        h = _mix_int(h ^ _mix_int(int(p) + 0x9E3779B97F4A7C15))
    return h


def _mix(x: np.ndarray) -> np.ndarray:
    """splitmix64 finaliser, in place on a uint64 array (returns it)."""
    x ^= x >> np.uint64(30)
    x *= np.uint64(0xBF58476D1CE4E5B9)
    x ^= x >> np.uint64(27)
    x *= np.uint64(0x94D049BB133111EB)
    x ^= x >> np.uint64(31)
    return x


def hash_u01(key: int, idx: np.ndarray) -> np.ndarray:
    """Uniform [0, 1) floats from (key, integer index array), deterministic."""
    x = idx.astype(np.uint64) + np.uint64(key)
    _mix(x)
    return (x >> np.uint64(11)).astype(np.float64) * (1.0 / (1 << 53))


@functools.lru_cache(maxsize=1)
def gauss_table() -> np.ndarray:
    """Inverse normal CDF at the centres of 65536 equal-probability bins (float32)."""
    return ndtri((np.arange(65536) + 0.5) / 65536.0).astype(np.float32)
