"""Plain data types exchanged between sensors (real or simulated) and perception."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

Box = tuple[float, float, float, float]
"""Axis-aligned pixel box (x0, y0, x1, y1) in full-resolution image pixels, x0 < x1, y0 < y1."""

DRONE_TYPES = ("phantom", "quadrotor", "inspire", "mavic", "fpv")
"""The SPEC's five target types: the classes of the models' optional auxiliary type heads."""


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
    """A region of a camera frame handed to a learned model: its pixels (RGB uint8, at the
    frame's full resolution), where it sits in the frame, and the detection box it is for
    (full-frame pixels)."""

    pixels: Any
    x0: float
    y0: float
    box: Box

    @property
    def box_in_patch(self) -> Box:
        x0, y0, x1, y1 = self.box
        return (x0 - self.x0, y0 - self.y0, x1 - self.x0, y1 - self.y0)
