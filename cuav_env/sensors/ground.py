"""Procedural ground texture evaluated per pixel where the camera ray meets the ground plane.

Why not a texture on the ground mesh: TinyRenderer samples textures nearest-texel with
UVs interpolated in float32, and an ROI rendered with its own off-axis frustum rounds those
UVs differently from the full frame (measured: 0.6 % of ground pixels off by up to 9 levels).
Here the ground is drawn untextured (white, so the renderer's value is the light's
shading) and its colour is a function of the world point (x, y) hit by each pixel's ray,
computed with elementwise float32 arithmetic only (no transcendental functions, whose SIMD
and scalar paths may round differently). The ROI is therefore exactly the crop of the full
frame, and the texture is also filtered by the pixel footprint (no aliasing far away) and
fades into the horizon haze (aerial perspective).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from cuav_env.sensors.sky import ray_directions
from perception.validation import Config, option

RGB = tuple[float, float, float]
_F = np.float32


@dataclass(frozen=True)
class GroundConfig(Config):
    """Colours (RGB in [0, 1]) and feature sizes (m) of a grass field."""

    base_rgb: RGB = option((0.30, 0.45, 0.19), ge=0.0, le=1.0, length=3, doc="mean grass colour")
    dry_rgb: RGB = option((0.50, 0.48, 0.28), ge=0.0, le=1.0, length=3, doc="colour of dry patches")
    dark_rgb: RGB = option((0.18, 0.30, 0.12), ge=0.0, le=1.0, length=3, doc="colour of dense patches")
    patch_m: float = option(60.0, gt=1.0, doc="size of dry/dense patches")
    detail_m: float = option(6.0, gt=0.1, doc="size of the mid-scale mottling")
    fine_m: float = option(1.2, gt=0.05, doc="size of the finest variation")
    haze_rgb: RGB = option((0.66, 0.71, 0.76), ge=0.0, le=1.0, length=3, doc="colour of distant ground")
    haze_half_m: float = option(1200.0, gt=1.0, doc="range at which the ground is half haze")
    seed: int = option(7, ge=0, doc="pattern seed")


def _hash01(ix: np.ndarray, iy: np.ndarray, seed: int) -> np.ndarray:
    """A float32 in [0, 1) per integer lattice point (elementwise integer hashing)."""
    h = (ix.astype(np.uint32) * np.uint32(0x8DA6B343)) ^ (iy.astype(np.uint32) * np.uint32(0xD8163841))
    h ^= np.uint32(seed * 0x9E3779B1 & 0xFFFFFFFF)
    h ^= h >> np.uint32(13)
    h *= np.uint32(0x5BD1E995)
    h ^= h >> np.uint32(15)
    return (h >> np.uint32(8)).astype(_F) * _F(1.0 / (1 << 24))


def _value_noise(x: np.ndarray, y: np.ndarray, scale: float, seed: int) -> np.ndarray:
    """Smooth noise in [0, 1] with features of size ``scale`` (m) at world points (x, y)."""
    u, v = x * _F(1.0 / scale), y * _F(1.0 / scale)
    fu, fv = np.floor(u), np.floor(v)
    tu, tv = u - fu, v - fv
    tu = tu * tu * (_F(3.0) - _F(2.0) * tu)
    tv = tv * tv * (_F(3.0) - _F(2.0) * tv)
    iu, iv = fu.astype(np.int64), fv.astype(np.int64)
    a, b = _hash01(iu, iv, seed), _hash01(iu + 1, iv, seed)
    c, d = _hash01(iu, iv + 1, seed), _hash01(iu + 1, iv + 1, seed)
    return (a + (b - a) * tu) + ((c + (d - c) * tu) - (a + (b - a) * tu)) * tv


def ground_albedo(config: GroundConfig, R_wc: np.ndarray, intrinsics: Sequence[float], camera_z: float,
                  roi: Sequence[int], out_size: Sequence[int] | None = None,
                  camera_xy: tuple[float, float] = (0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    """Ground colour (h, w, 3) float32 in [0, 1] for the output pixels of ``roi``, for a
    ground plane at z = 0 seen from a camera at height ``camera_z``, and the range (m) along
    each pixel's ray to the plane (exact, unlike the renderer's depth buffer; 1e9 where the
    ray does not go down). The caller only uses the pixels the renderer marked as ground."""
    d = ray_directions(R_wc, intrinsics, roi, out_size)
    dz = d[..., 2]
    down = dz < _F(-1e-6)
    t = np.where(down, _F(max(camera_z, 0.01)) / np.where(down, -dz, _F(1.0)), _F(1e9))
    x = _F(camera_xy[0]) + t * d[..., 0]
    y = _F(camera_xy[1]) + t * d[..., 1]
    fx = float(intrinsics[0])
    w = int(out_size[0]) if out_size is not None else roi[2] - roi[0]
    pix = (roi[2] - roi[0]) / w / fx  # angular size of an output pixel (rad)
    footprint = t * _F(pix) / np.maximum(-dz, _F(0.02))  # ground metres covered by one pixel
    s = config.seed
    patch = _value_noise(x, y, config.patch_m, s)
    detail = _value_noise(x, y, config.detail_m, s + 1)
    fine = _value_noise(x, y, config.fine_m, s + 2)
    # fade octaves whose features are smaller than the pixel footprint (anti-aliasing)
    k_detail = _F(1.0) / (_F(1.0) + footprint * _F(1.0 / config.detail_m) * footprint * _F(1.0 / config.detail_m))
    k_fine = _F(1.0) / (_F(1.0) + footprint * _F(1.0 / config.fine_m) * footprint * _F(1.0 / config.fine_m))
    dry = np.clip((patch - _F(0.55)) * _F(3.0), _F(0.0), _F(1.0))
    dense = np.clip((_F(0.45) - patch) * _F(3.0), _F(0.0), _F(1.0))
    mottle = _F(0.82) + _F(0.36) * (_F(0.5) + (detail - _F(0.5)) * k_detail) \
        + _F(0.2) * (fine - _F(0.5)) * k_fine
    haze = t / (t + _F(config.haze_half_m))  # rational, not exp: exact across array shapes
    out = np.empty((*t.shape, 3), dtype=_F)
    for c in range(3):
        col = _F(config.base_rgb[c]) + (_F(config.dry_rgb[c]) - _F(config.base_rgb[c])) * dry \
            + (_F(config.dark_rgb[c]) - _F(config.base_rgb[c])) * dense
        out[..., c] = col * mottle * (_F(1.0) - haze) + _F(config.haze_rgb[c]) * haze
    return out, t


def shade_ground(rgb: np.ndarray, mask: np.ndarray, albedo: np.ndarray) -> np.ndarray:
    """Replace the masked (white, lit) ground pixels of ``rgb`` by albedo x rendered shading."""
    out = rgb.copy()
    shading = rgb[mask].astype(_F) * _F(1.0 / 255.0)
    out[mask] = np.clip(albedo[mask] * shading * _F(255.0) + _F(0.5), _F(0.0), _F(255.0)).astype(np.uint8)
    return out
