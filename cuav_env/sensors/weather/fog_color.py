"""Colour shift and Koschmieder fog (exact for ROIs), and the range image fog needs."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from cuav_env.sensors.weather.config import ColorConfig, FogConfig
from cuav_env.sensors.weather.image import check_depth, check_image, planar, scratch, to_u8


def _color_matrix(cfg: ColorConfig) -> tuple[np.ndarray, float]:
    """The colour change as one affine map ``out = M @ rgb + offset`` (DN)."""
    g = np.diag(np.asarray(cfg.tint_rgb, dtype=np.float64) * cfg.brightness)
    luma = np.array([[0.299, 0.587, 0.114]])
    sat = cfg.saturation * np.eye(3) + (1.0 - cfg.saturation) * np.ones((3, 1)) @ luma
    return cfg.contrast * sat @ g, 127.5 * (1.0 - cfg.contrast)


def shift_color(img: np.ndarray, cfg: ColorConfig) -> None:
    """In place on float32 planar (3, h, w) in DN: tint * brightness, saturation about the luma,
    contrast about mid-grey."""
    if cfg.is_identity():
        return
    f32 = np.float32
    m, off = _color_matrix(cfg)
    sh = img.shape[1:]
    tmp = scratch("tmp", sh)
    new01 = [scratch("c0", sh), scratch("c1", sh)]
    for c in range(3):  # channels 0, 1 into buffers (the originals are still needed), 2 in place
        out = new01[c] if c < 2 else img[2]
        if c < 2:
            np.multiply(img[2], f32(m[c, 2]), out=out)
        else:
            out *= f32(m[c, 2])
        out += np.multiply(img[0], f32(m[c, 0]), out=tmp)
        out += np.multiply(img[1], f32(m[c, 1]), out=tmp)
        if off != 0.0:
            out += f32(off)
    img[0] = new01[0]
    img[1] = new01[1]


def apply_color(image: np.ndarray, config: ColorConfig) -> np.ndarray:
    """Brightness, tint, saturation (about the pixel's luma) and contrast (about mid-grey). Exact for ROIs."""
    img = planar(check_image(image))
    shift_color(img, config)
    return to_u8(img)


def add_fog(img: np.ndarray, depth: np.ndarray, cfg: FogConfig) -> None:
    """In place on float32 planar (3, h, w)."""
    f32 = np.float32
    t = scratch("fog", depth.shape)
    if cfg.max_range_m is not None:
        np.minimum(depth, f32(cfg.max_range_m), out=t)
        t *= f32(-3.912 / cfg.visibility_m)
    else:
        np.multiply(depth, f32(-3.912 / cfg.visibility_m), out=t)  # Koschmieder: 2 % at the visibility
    np.exp(t, out=t)
    for c in range(3):
        fog = f32(cfg.color_rgb[c] * 255.0)
        ch = img[c]
        ch -= fog
        ch *= t
        ch += fog


def range_image(
    z_depth_m: np.ndarray,
    intrinsics: Sequence[float],
    roi: Sequence[float],
    seg: np.ndarray | None = None,
) -> np.ndarray:
    """Range along each pixel's ray (m, float32) from a z-buffer depth, ``inf`` where ``seg == -1``.

    ``z_depth_m`` (h, w) is the metric depth along the optical axis (PyBullet:
    ``far * near / (far - (far - near) * zbuf)``); ``intrinsics`` = (fx, fy, cx, cy) at full
    resolution; ``roi`` = (x0, y0, x1, y1) the full-frame rectangle the image covers. The
    result is what :func:`apply_weather` wants as ``depth_m``; it is exact for ROIs.
    """
    z = np.asarray(z_depth_m, dtype=np.float32)
    if z.ndim != 2:
        raise ValueError(f"z_depth_m: shape {z.shape} not allowed; expected (h, w)")
    if len(intrinsics) != 4 or not (intrinsics[0] > 0 and intrinsics[1] > 0):
        raise ValueError(f"intrinsics: {intrinsics!r} must be (fx, fy, cx, cy) with fx, fy > 0")
    if len(roi) != 4 or not (roi[2] > roi[0] and roi[3] > roi[1]):
        raise ValueError(f"roi: {roi!r} must be (x0, y0, x1, y1) with x0 < x1 and y0 < y1")
    h, w = z.shape
    fx, fy, cx, cy = (float(v) for v in intrinsics)
    x0, y0, x1, y1 = (float(v) for v in roi)
    a = (x0 + (np.arange(w) + 0.5) * ((x1 - x0) / w) - cx) / fx
    b = (y0 + (np.arange(h) + 0.5) * ((y1 - y0) / h) - cy) / fy
    norm = np.sqrt((b * b)[:, None] + (a * a + 1.0)[None, :]).astype(np.float32)
    out = z * norm
    if seg is not None:
        seg = np.asarray(seg)
        if seg.shape != z.shape:
            raise ValueError(f"seg: shape {seg.shape} does not match z_depth_m's {z.shape}")
        out[seg == -1] = np.inf
    return out


def apply_fog(image: np.ndarray, depth_m: np.ndarray, config: FogConfig) -> np.ndarray:
    """Koschmieder fog from the per-pixel range along the ray (m; inf where nothing was drawn).

    A z-buffer depth can be used as an approximation; the exact range is
    ``z * |(u - cx) / fx, (v - cy) / fy, 1|``. Exact for ROIs.
    """
    image = check_image(image)
    depth = check_depth(depth_m, image.shape[:2])
    if depth is None:
        raise ValueError("depth_m: fog needs the range image (h, w) in metres, got None")
    img = planar(image)
    add_fog(img, depth, config)
    return to_u8(img)
