"""Pinhole camera intrinsics shared by the simulator camera and the real-data tools.

Pixel (u, v): u right, v down, origin at the top-left corner of the top-left pixel, pixel
centres at half-integers; the camera frame is OpenCV's (x right, y down, z forward).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from perception.validation import Config, ConfigError, option


@dataclass(frozen=True)
class Intrinsics(Config):
    """Image size (px) and pinhole parameters fx, fy, cx, cy (px)."""

    width: int = option(gt=0, doc="image width (px)")
    height: int = option(gt=0, doc="image height (px)")
    fx: float = option(gt=0, doc="focal length along u (px)")
    fy: float = option(gt=0, doc="focal length along v (px)")
    cx: float = option(doc="principal point u (px)")
    cy: float = option(doc="principal point v (px)")

    def validate(self) -> None:
        for name in ("width", "height"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int):
                raise ConfigError(name, f"{v!r} is not allowed; expected a positive integer")
        for name in ("cx", "cy"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise ConfigError(name, f"{v!r} is not allowed; expected a finite number (px)")

    @classmethod
    def from_hfov(cls, width: int, height: int, hfov_deg: float) -> Intrinsics:
        """Square-pixel intrinsics per the conventions: fx = fy = (W/2)/tan(hfov/2), cx = W/2, cy = H/2."""
        if isinstance(hfov_deg, bool) or not isinstance(hfov_deg, int | float) or not 0.0 < hfov_deg < 180.0:
            raise ConfigError("hfov_deg", f"{hfov_deg!r} is not allowed; expected 0 < hfov_deg < 180")
        f = 0.5 * width / math.tan(math.radians(hfov_deg) / 2.0)
        return cls(width=width, height=height, fx=f, fy=f, cx=width / 2.0, cy=height / 2.0)

    @property
    def hfov(self) -> float:
        """Horizontal field of view (rad) across the full width, centred principal point assumed."""
        return 2.0 * math.atan(0.5 * self.width / self.fx)

    @property
    def vfov(self) -> float:
        """Vertical field of view (rad): 2·atan(tan(hfov/2)·(H/W)·(fx/fy)), i.e. from hfov and aspect."""
        return 2.0 * math.atan(0.5 * self.height / self.fy)

    @property
    def K(self) -> np.ndarray:
        """The 3x3 camera matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def scaled(self, factor: float) -> Intrinsics:
        """The same camera at ``factor`` times the resolution (e.g. 0.5 for half size)."""
        if not factor > 0:
            raise ConfigError("factor", f"{factor!r} is not allowed; expected > 0")
        return Intrinsics(
            width=max(1, round(self.width * factor)),
            height=max(1, round(self.height * factor)),
            fx=self.fx * factor,
            fy=self.fy * factor,
            cx=self.cx * factor,
            cy=self.cy * factor,
        )

    def project(self, points_camera: np.ndarray) -> np.ndarray:
        """Camera-frame point(s) (..., 3) with z > 0 to pixel (u, v) (..., 2)."""
        p = np.asarray(points_camera, dtype=float)
        if p.shape[-1:] != (3,):
            raise ValueError(f"points_camera: shape {p.shape} is not allowed; expected (..., 3)")
        if np.any(p[..., 2] <= 0):
            raise ValueError("points_camera: z must be > 0 (in front of the camera)")
        return np.stack(
            [self.cx + self.fx * p[..., 0] / p[..., 2], self.cy + self.fy * p[..., 1] / p[..., 2]], axis=-1
        )

    def ray(self, u: float | np.ndarray, v: float | np.ndarray) -> np.ndarray:
        """Unnormalised camera-frame ray(s) (x, y, 1) through pixel (u, v), shape (..., 3)."""
        u, v = np.broadcast_arrays(np.asarray(u, dtype=float), np.asarray(v, dtype=float))
        return np.stack([(u - self.cx) / self.fx, (v - self.cy) / self.fy, np.ones_like(u)], axis=-1)

    def contains(self, u: float, v: float) -> bool:
        """Whether pixel coordinate (u, v) lies inside the image."""
        return 0.0 <= u <= self.width and 0.0 <= v <= self.height
