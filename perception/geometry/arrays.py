"""The array type alias and the shape check shared by the geometry modules."""

from __future__ import annotations

import numpy as np

ArrayLike = np.ndarray | float


def check_shape(name: str, a: np.ndarray, tail: tuple[int, ...]) -> None:
    """Raise a ValueError naming ``name`` unless ``a`` has the trailing shape ``tail``."""
    if a.shape[a.ndim - len(tail) :] != tail or a.ndim < len(tail):
        want = ", ".join(map(str, tail))
        raise ValueError(f"{name}: shape {a.shape} is not allowed; expected (..., {want})")
