"""The image plumbing shared by the effects: argument checks, where an image lies in the full
frame (:class:`Place`), uint8 <-> float32 planar conversion and the scratch buffers."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from cuav_env.sensors.scratch import Scratch

scratch = Scratch(max_keep=1 << 18)  # reusable per-pixel temporaries (images up to 262k px, <= ~12 MB)


def check_image(image: np.ndarray, name: str = "image") -> np.ndarray:
    """The image as an array, checked to be RGB uint8 (h, w, 3); ``name`` names it in the error."""
    image = np.asarray(image)
    if image.ndim != 3 or image.shape[2] != 3 or image.shape[0] < 1 or image.shape[1] < 1:
        raise ValueError(f"{name}: shape {image.shape} not allowed; expected (h, w, 3)")
    if image.dtype != np.uint8:
        raise ValueError(f"{name}: dtype {image.dtype} not allowed; expected uint8")
    return image


def check_depth(depth_m: np.ndarray | None, shape: tuple[int, int]) -> np.ndarray | None:
    """The range image as contiguous float32 (None stays None), checked against the image's (h, w)."""
    if depth_m is None:
        return None
    d = np.asarray(depth_m)
    if d.shape != shape:
        raise ValueError(f"depth_m: shape {d.shape} does not match the image's (h, w) = {shape}")
    if np.any(np.isnan(d)) or np.any(d < 0):
        raise ValueError("depth_m: values must be >= 0 (use inf for pixels without geometry), got NaN or < 0")
    return np.ascontiguousarray(d, dtype=np.float32)


@dataclass(frozen=True)
class Place:
    """Where an image lies in the full frame: its pixel (i, j) centre is at full-resolution
    (x0 + (j + 0.5) * sx, y0 + (i + 0.5) * sy)."""

    x0: float
    y0: float
    sx: float
    sy: float
    w: int
    h: int
    full_w: int
    full_h: int

    def u(self) -> np.ndarray:
        return self.x0 + (np.arange(self.w, dtype=np.float64) + 0.5) * self.sx

    def v(self) -> np.ndarray:
        return self.y0 + (np.arange(self.h, dtype=np.float64) + 0.5) * self.sy


def place(
    image: np.ndarray, x0: int, y0: int, full_w: int, full_h: int, x1: float | None, y1: float | None
) -> Place:
    """The :class:`Place` of ``image`` covering ``[x0, x1) x [y0, y1)`` of a ``full_w x full_h`` frame."""
    for name, val in (("x0", x0), ("y0", y0), ("full_w", full_w), ("full_h", full_h)):
        if isinstance(val, bool) or not isinstance(val, int | np.integer):
            raise ValueError(f"{name}: {val!r} must be an integer (full-resolution pixels)")
    if full_w < 1 or full_h < 1:
        raise ValueError(f"full_w, full_h: {(full_w, full_h)!r} must be >= 1")
    h, w = image.shape[:2]
    x1 = x0 + w if x1 is None else x1
    y1 = y0 + h if y1 is None else y1
    if not (x1 > x0 and y1 > y0):
        raise ValueError(f"x1, y1: {(x1, y1)!r} must exceed x0, y0 = {(x0, y0)!r}")
    return Place(float(x0), float(y0), (x1 - x0) / w, (y1 - y0) / h, w, h, int(full_w), int(full_h))


def check_frame_seed(frame_index: int, seed: int) -> None:
    """Both must be non-negative integers."""
    if isinstance(frame_index, bool) or not isinstance(frame_index, int | np.integer) or frame_index < 0:
        raise ValueError(f"frame_index: {frame_index!r} must be a non-negative integer")
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"seed: {seed!r} must be a non-negative integer")


def planar(image: np.ndarray) -> np.ndarray:
    """uint8 (h, w, 3) -> float32 planar (3, h, w): each channel contiguous, for fast in-place math."""
    out = np.empty((3,) + image.shape[:2], dtype=np.float32)
    for c, plane in enumerate(cv2.split(np.ascontiguousarray(image))):
        out[c] = plane
    return out


def to_u8(img: np.ndarray) -> np.ndarray:
    """float32 planar (3, h, w) -> rounded, clipped uint8 (h, w, 3). Modifies ``img``."""
    planes = []
    for c in range(3):
        ch = img[c]
        ch += np.float32(0.5)
        np.clip(ch, np.float32(0.0), np.float32(255.0), out=ch)
        planes.append(ch.astype(np.uint8))
    return cv2.merge(planes)
