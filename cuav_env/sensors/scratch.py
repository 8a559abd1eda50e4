"""Per-thread reusable work buffers for the per-pixel image code (sky, weather).

A render that asks for its temporaries here allocates (and page-faults) almost nothing.
"""

from __future__ import annotations

import math
import threading
from typing import Any

import numpy as np


class Scratch(threading.local):
    """Per-thread reusable work buffers, so a render allocates (and page-faults) almost nothing.

    A buffer is a temporary: valid until the next request under the same name. Requests above
    ``max_keep`` elements get a fresh array (not kept), which bounds the memory held. A kept
    buffer has at least ``min_size`` elements (capped at ``max_keep``), so that small requests
    of growing size do not reallocate each time.
    """

    def __init__(self, max_keep: int = 1 << 20, min_size: int = 1 << 16) -> None:
        self.bufs: dict[tuple[str, Any], np.ndarray] = {}
        self.max_keep = max_keep
        self.min_size = min_size

    def __call__(self, name: str, shape: tuple[int, ...], dtype: Any = np.float32) -> np.ndarray:
        n = math.prod(shape)
        if n > self.max_keep:
            return np.empty(shape, dtype=dtype)
        key = (name, np.dtype(dtype))
        buf = self.bufs.get(key)
        if buf is None or buf.size < n:
            buf = np.empty(max(n, min(self.min_size, self.max_keep)), dtype=dtype)
            self.bufs[key] = buf
        return buf[:n].reshape(shape)
