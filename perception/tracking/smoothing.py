"""Moving-average smoothing, the simple baseline the published work compares the Kalman filter with."""

from __future__ import annotations

from collections import deque

import numpy as np


def _check_window(window: int) -> int:
    if isinstance(window, bool) or not isinstance(window, int) or window < 1:
        raise ValueError(f"window: {window!r} is not allowed; expected an integer >= 1")
    return window


class MovingAverage:
    """Causal moving average over the last ``window`` values (scalars or arrays of one shape)."""

    def __init__(self, window: int = 10):
        self.window = _check_window(window)
        self._buf: deque[np.ndarray] = deque(maxlen=self.window)
        self._sum: np.ndarray | None = None

    def reset(self) -> None:
        """Forget all values."""
        self._buf.clear()
        self._sum = None

    def __len__(self) -> int:
        return len(self._buf)

    def update(self, value: np.ndarray | float) -> np.ndarray:
        """Add ``value`` and return the mean of the last ``window`` values (fewer at the start)."""
        v = np.array(value, dtype=float)
        if self._sum is not None and v.shape != self._sum.shape:
            raise ValueError(f"value: shape {v.shape} is not allowed; expected {self._sum.shape}")
        if self._sum is None:
            self._sum = np.zeros_like(v)
        if len(self._buf) == self.window:
            self._sum -= self._buf[0]
        self._buf.append(v)
        self._sum += v
        return self._sum / len(self._buf)

    @property
    def value(self) -> np.ndarray | None:
        """The current mean, or None before the first value."""
        return None if self._sum is None else self._sum / len(self._buf)


def moving_average(series: np.ndarray, window: int) -> np.ndarray:
    """Causal moving average of ``series`` (T, ...) along axis 0; the first rows average what exists."""
    _check_window(window)
    x = np.asarray(series, dtype=float)
    if x.ndim == 0 or x.shape[0] == 0:
        raise ValueError(f"series: shape {x.shape} is not allowed; expected (T, ...) with T >= 1")
    c = np.cumsum(x, axis=0)
    out = c.copy()
    out[window:] = c[window:] - c[:-window]
    n = np.minimum(np.arange(1, x.shape[0] + 1), window).reshape((-1,) + (1,) * (x.ndim - 1))
    return out / n
