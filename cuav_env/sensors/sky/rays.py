"""World-frame ray directions of a camera's output pixels (full frame or ROI, any output size).

The rays are built from separable per-row and per-column float32 terms, so a pixel's ray is
computed by the same operations whatever the extent of the image (ROI == crop, bit for bit).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike


def check_geometry(
    R_wc: ArrayLike, intrinsics: Sequence[float], roi: Sequence[int], out_size: Sequence[int] | None
) -> tuple[np.ndarray, tuple[float, float, float, float], tuple[int, int, int, int], tuple[int, int]]:
    """The arguments of :func:`ray_directions`, checked, as (R, (fx, fy, cx, cy), (x0, y0, x1, y1), (w, h))."""
    R = np.asarray(R_wc, dtype=np.float64)
    if R.shape != (3, 3) or not np.all(np.isfinite(R)):
        raise ValueError(f"R_wc: expected a finite 3x3 camera-to-world rotation, got shape {R.shape}")
    if float(np.abs(R.T @ R - np.eye(3)).max()) > 1e-6:
        raise ValueError("R_wc: not a rotation matrix (R^T R != I); allowed: orthonormal 3x3")
    if len(intrinsics) != 4:
        raise ValueError(f"intrinsics: {intrinsics!r} must be (fx, fy, cx, cy)")
    fx, fy, cx, cy = (float(v) for v in intrinsics)
    if not (fx > 0 and fy > 0 and math.isfinite(cx) and math.isfinite(cy)):
        raise ValueError(f"intrinsics: {intrinsics!r} not allowed; fx, fy must be > 0 and cx, cy finite")
    if len(roi) != 4 or not all(isinstance(v, int | np.integer) for v in roi):
        raise ValueError(f"roi: {roi!r} must be four integers (x0, y0, x1, y1) in full-resolution pixels")
    x0, y0, x1, y1 = (int(v) for v in roi)
    if x1 <= x0 or y1 <= y0:
        raise ValueError(f"roi: {roi!r} is empty; allowed: x0 < x1 and y0 < y1")
    if out_size is None:
        out_size = (x1 - x0, y1 - y0)
    if len(out_size) != 2 or not all(isinstance(v, int | np.integer) and v > 0 for v in out_size):
        raise ValueError(f"out_size: {out_size!r} must be two positive integers (width, height)")
    return R, (fx, fy, cx, cy), (x0, y0, x1, y1), (int(out_size[0]), int(out_size[1]))


def ray_terms(
    R: np.ndarray,
    intr: tuple[float, float, float, float],
    roi: tuple[int, int, int, int],
    size: tuple[int, int],
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per-row and per-column float32 terms of the world ray d = R @ (a, b, 1).

    Component k of the (un-normalised) ray of pixel (i, j) is ``row[k][i] + col[k][j]``; it is
    separable because a depends on the column only and b on the row only. Each pixel's value
    is then produced by the same float32 operations whatever the image extent (ROI == crop).
    """
    fx, fy, cx, cy = intr
    x0, y0, x1, y1 = roi
    w, h = size
    # Full-resolution coordinates of the output pixel centres (exact half-integers at native size).
    u = x0 + (np.arange(w, dtype=np.float64) + 0.5) * ((x1 - x0) / w)
    v = y0 + (np.arange(h, dtype=np.float64) + 0.5) * ((y1 - y0) / h)
    a = (u - cx) / fx
    b = (v - cy) / fy
    return [((R[k, 1] * b).astype(np.float32), (R[k, 0] * a + R[k, 2]).astype(np.float32)) for k in range(3)]


def _rays(
    R: np.ndarray,
    intr: tuple[float, float, float, float],
    roi: tuple[int, int, int, int],
    size: tuple[int, int],
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Un-normalised world ray directions (dx, dy, dz), float32 (h, w) each."""
    t = ray_terms(R, intr, roi, size)
    return tuple(row[:, None] + col[None, :] for row, col in t)  # type: ignore[return-value]


def ray_directions(
    R_wc: ArrayLike,
    intrinsics: Sequence[float],
    roi: Sequence[int],
    out_size: Sequence[int] | None = None,
) -> np.ndarray:
    """Unit world-frame ray directions (h, w, 3), float32, of the output pixels' centres.

    ``R_wc`` rotates camera-frame vectors (x right, y down, z forward) into the world;
    ``intrinsics`` = (fx, fy, cx, cy) at full resolution; ``roi`` = (x0, y0, x1, y1) in
    full-resolution pixels; ``out_size`` = (w, h) of the output (default: the ROI's size).
    The norm of the un-normalised ray (a, b, 1) is also the factor that converts a z-depth
    into a range along the ray: ``range = z_depth * |(a, b, 1)|``.
    """
    R, intr, r, size = check_geometry(R_wc, intrinsics, roi, out_size)
    dx, dy, dz = _rays(R, intr, r, size)
    inv = np.float32(1.0) / np.sqrt(dx * dx + dy * dy + dz * dz)
    return np.stack([dx * inv, dy * inv, dz * inv], axis=-1)
