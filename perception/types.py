"""Plain data types exchanged between sensors (real or simulated) and perception."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from perception.validation import is_finite_number

Box = tuple[float, float, float, float]
"""Axis-aligned pixel box (x0, y0, x1, y1) in full-resolution image pixels, x0 < x1, y0 < y1."""

DRONE_TYPES = ("phantom", "quadrotor", "inspire", "mavic", "fpv")
"""The SPEC's five target types: the classes of the models' optional auxiliary type heads."""


def check_box(name: str, box: object) -> Box:
    """``box`` as a :data:`Box` of floats; ValueError naming ``name`` unless it is four finite numbers
    with x0 < x1 and y0 < y1 (a detector's box has a size)."""
    try:
        values = tuple(box)  # type: ignore[arg-type]
    except TypeError:
        values = ()
    if len(values) != 4 or not all(is_finite_number(v) for v in values):
        raise ValueError(f"{name}: {box!r} is not allowed; expected four finite numbers (x0, y0, x1, y1) in pixels")
    x0, y0, x1, y1 = (float(v) for v in values)
    if not (x0 < x1 and y0 < y1):
        raise ValueError(f"{name}: {box!r} is not allowed; expected x0 < x1 and y0 < y1 (a box with a size)")
    return (x0, y0, x1, y1)


@dataclass(frozen=True, slots=True)
class Detection:
    """One detector output: a box, its confidence in [0, 1], and the frame's time stamp (s).

    ``truth_id`` exists only so simulation tools can score detections (the id of the target
    that produced it, or -1 for a false alarm); perception never reads it.
    """

    box: Box
    confidence: float
    t: float
    truth_id: int | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "box", check_box("detection.box", self.box))
        if not is_finite_number(self.confidence) or not 0.0 <= self.confidence <= 1.0:
            raise ValueError(f"detection.confidence: {self.confidence!r} is not allowed; expected a number in [0, 1]")
        if not is_finite_number(self.t):
            raise ValueError(f"detection.t: {self.t!r} is not allowed; expected a finite time stamp in seconds")

    @property
    def time(self) -> float:
        """The frame's time stamp (s): ``t`` under the name DESIGN.md gives it."""
        return self.t

    @property
    def center(self) -> tuple[float, float]:
        x0, y0, x1, y1 = self.box
        return (0.5 * (x0 + x1), 0.5 * (y0 + y1))

    @property
    def width(self) -> float:
        return self.box[2] - self.box[0]

    @property
    def height(self) -> float:
        return self.box[3] - self.box[1]


@dataclass(frozen=True, slots=True)
class ImagePatch:
    """A region of a camera frame handed to a learned model: its pixels (an RGB, not BGR, uint8 array
    (H, W, 3) at the frame's full resolution), where its top-left pixel sits in the frame, and the
    detection box it is for (full-frame pixels; it must overlap the region).
    :func:`perception.learned.patch_from_frame` makes one from a whole frame and a box."""

    pixels: Any
    x0: float
    y0: float
    box: Box

    def __post_init__(self) -> None:
        px = self.pixels
        if not isinstance(px, np.ndarray):
            raise ValueError(f"patch.pixels: {type(px).__name__} is not allowed; expected a numpy uint8 array "
                             "(H, W, 3), RGB")
        if px.ndim != 3 or px.shape[2] != 3 or px.shape[0] == 0 or px.shape[1] == 0:
            raise ValueError(f"patch.pixels: shape {px.shape} is not allowed; expected (H, W, 3) with H, W >= 1, "
                             "RGB (convert grey or RGBA images first)")
        if px.dtype != np.uint8:
            raise ValueError(f"patch.pixels: dtype {px.dtype} is not allowed; expected uint8 (0-255), as the "
                             "models were trained (e.g. (img * 255).round().astype(np.uint8) for floats in [0, 1])")
        for field in ("x0", "y0"):
            if not is_finite_number(getattr(self, field)):
                raise ValueError(f"patch.{field}: {getattr(self, field)!r} is not allowed; expected a finite "
                                 "pixel coordinate of the region's top-left corner in the frame")
        box = check_box("patch.box", self.box)
        object.__setattr__(self, "box", box)
        h, w = px.shape[:2]
        if box[2] <= self.x0 or box[0] >= self.x0 + w or box[3] <= self.y0 or box[1] >= self.y0 + h:
            raise ValueError(f"patch.box: {box!r} is not allowed; it lies outside the region the patch covers "
                             f"(x {self.x0}..{self.x0 + w}, y {self.y0}..{self.y0 + h} in frame pixels)")

    @property
    def box_in_patch(self) -> Box:
        x0, y0, x1, y1 = self.box
        return (x0 - self.x0, y0 - self.y0, x1 - self.x0, y1 - self.y0)
