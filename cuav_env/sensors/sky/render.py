"""Rendering the sky of a camera's output pixels (:func:`sky_image`) and compositing it behind the
scene (:func:`composite`); see the package docstring for the exactness rules."""

from __future__ import annotations

import math
from collections.abc import Sequence

import cv2
import numpy as np
from numpy.typing import ArrayLike

from cuav_env.sensors.scratch import Scratch
from cuav_env.sensors.sky.config import SkyConfig, sun_direction
from cuav_env.sensors.sky.rays import check_geometry, ray_terms
from cuav_env.sensors.sky.tables import (
    NA,
    NN,
    NOISE_MAX,
    NS,
    TEX_FEATURE,
    TEX_SIZE,
    cloud_luts,
    cloud_texture,
    sky_luts,
)

_CHUNK_PIXELS = 65536  # rows are processed in blocks of about this many pixels


_scratch = Scratch(min_size=_CHUNK_PIXELS)


def sky_image(
    config: SkyConfig,
    R_wc: ArrayLike,
    intrinsics: Sequence[float],
    roi: Sequence[int],
    out_size: Sequence[int] | None = None,
    *,
    seed: int | None = None,
) -> np.ndarray:
    """The sky seen by the output pixels, RGB uint8 of shape (h, w, 3).

    Arguments as in :func:`ray_directions`. ``seed`` overrides ``config.seed`` (the cloud
    pattern). Rendering an ROI at its native size gives exactly the crop of the full frame.
    Clouds also fade where one output pixel covers several texels of the cloud pattern (an
    anti-aliasing step), so a low-resolution frame shows slightly fewer clouds near the horizon.
    """
    if not isinstance(config, SkyConfig):
        raise ValueError(f"config: expected a SkyConfig, got {type(config).__name__}")
    R, intr, r, size = check_geometry(R_wc, intrinsics, roi, out_size)
    seed = config.seed if seed is None else seed
    if not isinstance(seed, int | np.integer) or isinstance(seed, bool) or seed < 0:
        raise ValueError(f"seed: {seed!r} must be a non-negative integer")
    terms = ray_terms(R, intr, r, size)
    w, h = size
    pix = max((r[2] - r[0]) / w / intr[0], (r[3] - r[1]) / h / intr[1])  # angular size of a pixel (rad)
    out = np.empty((h, w, 3), dtype=np.uint8)
    step = max(1, _CHUNK_PIXELS // w)
    for i0 in range(0, h, step):
        i1 = min(h, i0 + step)
        rows = [(row[i0:i1], col) for row, col in terms]
        _sky_block(config, int(seed), rows, pix, out[i0:i1])
    return out


def _sky_block(
    config: SkyConfig, seed: int, terms: list[tuple[np.ndarray, np.ndarray]], pix: float, out: np.ndarray
) -> None:
    """Sky for a block of rows into ``out`` (hb, w, 3) uint8; ``terms`` as from `ray_terms`.

    Written with in-place operations on reusable buffers: the per-pixel arithmetic is the
    same as the plain expressions in the comments, only without temporaries.
    """
    f32 = np.float32
    hb, w = out.shape[:2]
    sh = (hb, w)
    lut = sky_luts(config)
    d = [np.add(row[:, None], col[None, :], out=_scratch(f"d{k}", sh)) for k, (row, col) in enumerate(terms)]
    dx, dy, dz = d
    tmp = _scratch("tmp", sh)
    inv = _scratch("inv", sh)
    np.multiply(dx, dx, out=inv)  # inv = 1 / |d|
    inv += np.multiply(dy, dy, out=tmp)
    inv += np.multiply(dz, dz, out=tmp)
    np.sqrt(inv, out=inv)
    np.divide(f32(1.0), inv, out=inv)
    s = np.multiply(dz, inv, out=_scratch("s", sh))  # sin(elevation)
    # i_s = round((clip(s, -1, 1) + 1) * NS/2)
    np.clip(s, f32(-1.0), f32(1.0), out=tmp)
    tmp += f32(1.0)
    tmp *= f32(NS / 2)
    tmp += f32(0.5)
    i_s = _scratch("i_s", sh, np.intp)
    np.copyto(i_s, tmp, casting="unsafe")
    # i_a = round(sqrt(max(1 - cos(angle to sun), 0)) * NA/sqrt2), as sqrt(max(K2 - K2 cos, 0))
    k2 = NA * NA / 2.0
    sun = sun_direction(config) * k2
    cos = _scratch("cos", sh)
    np.multiply(dx, f32(sun[0]), out=cos)
    cos += np.multiply(dy, f32(sun[1]), out=tmp)
    cos += np.multiply(dz, f32(sun[2]), out=tmp)
    cos *= inv
    np.subtract(f32(k2), cos, out=cos)
    np.maximum(cos, f32(0.0), out=cos)
    np.sqrt(cos, out=cos)
    cos += f32(0.5)
    np.minimum(cos, f32(NA), out=cos)
    i_a = _scratch("i_a", sh, np.intp)
    np.copyto(i_a, cos, casting="unsafe")
    keep_gain = np.take(lut["keep_gain"], i_s, out=_scratch("kg", sh))
    sun_i = np.take(lut["sun"], i_a, out=_scratch("sun_i", sh))
    ks = np.multiply(keep_gain, sun_i, out=_scratch("ks", sh))
    val = []
    for c in range(3):  # val = final(s) + sun_rgb * keep * gain * sun(angle)
        v = np.take(lut["final"][c], i_s, out=_scratch(f"val{c}", sh))
        v += np.multiply(ks, f32(config.sun_rgb[c]), out=tmp)
        val.append(v)

    above = np.greater(s, f32(0.0), out=_scratch("above", sh, np.bool_))
    if config.cloud_cover > 0.0 and above.any():
        # Only the bounding rectangle of the rays that go up can meet the cloud layer.
        rows = np.flatnonzero(above.any(axis=1))
        cols = np.flatnonzero(above.any(axis=0))
        sl = (slice(rows[0], rows[-1] + 1), slice(cols[0], cols[-1] + 1))
        _clouds(config, seed, pix, sl, dx, dy, dz, inv, s, above, i_s, i_a, keep_gain, sun_i, val)

    for c in range(3):
        np.clip(val[c], f32(0.0), f32(255.0), out=val[c])
        out[..., c] = val[c]


def _clouds(
    config: SkyConfig, seed: int, pix: float, sl: tuple[slice, slice],
    dx: np.ndarray, dy: np.ndarray, dz: np.ndarray, inv: np.ndarray, s: np.ndarray, above: np.ndarray,
    i_s: np.ndarray, i_a: np.ndarray, keep_gain: np.ndarray, sun_i: np.ndarray, val: list[np.ndarray],
) -> None:
    """Add the cloud layer to ``val`` (output values per channel) inside the rectangle ``sl``."""
    f32 = np.float32
    lut = sky_luts(config)
    tex, _ = cloud_texture(seed, float(config.cloud_roughness))
    alpha_lut, thick_lut = cloud_luts(config, seed)
    n = TEX_SIZE
    sub = (sl[0].stop - sl[0].start, sl[1].stop - sl[1].start)
    a = _scratch("c_a", sub)
    b = _scratch("c_b", sub)
    # Texel coordinates where the ray meets the layer: q = (dx, dy) * k / max(dz, 0.02 |d|).
    k = config.cloud_altitude_m / config.cloud_scale_m * TEX_FEATURE
    scale = np.divide(f32(0.02), inv[sl], out=_scratch("c_scale", sub))
    np.maximum(scale, dz[sl], out=scale)
    np.divide(f32(k), scale, out=scale)
    qx = np.multiply(dx[sl], scale, out=_scratch("c_qx", sub))
    qy = np.multiply(dy[sl], scale, out=_scratch("c_qy", sub))
    # cv2.remap keeps integer coordinates in 16 bits: wrap into [0, N) when needed (subtracting a
    # multiple of N = 2^9 is exact in float32, and remap wraps too, so both give the same pixel).
    # Then a bilinear look-up; remap computes each output pixel from its own coordinates only.
    for q in (qx, qy):
        if q.size and max(-float(q.min()), float(q.max())) > 16384.0:
            np.multiply(q, f32(1.0 / n), out=a)
            np.floor(a, out=a)
            a *= f32(n)
            q -= a
    noise = cv2.remap(tex, qx, qy, cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)
    ix = _scratch("c_ix", sub, np.intp)
    # Cloud opacity and thickness from the noise value (tables), index = round((noise + M) * NN / 2M).
    np.clip(noise, f32(-NOISE_MAX), f32(NOISE_MAX), out=noise)
    noise += f32(NOISE_MAX)
    noise *= f32(NN / (2.0 * NOISE_MAX))
    noise += f32(0.5)
    np.copyto(ix, noise, casting="unsafe")
    alpha = np.take(alpha_lut, ix, out=_scratch("c_alpha", sub))
    thick = np.take(thick_lut, ix, out=_scratch("c_thick", sub))
    # fade = smooth(ss / sin(fade)) / (1 + foot^2), ss = max(s, 0.02): toward the horizon, and
    # where one output pixel spans a good part of a cloud (k pix / ss^2 texels radially; a
    # cloud is TEX_FEATURE texels), the clouds blend into a uniform band of the mean cover.
    ss = np.maximum(s[sl], f32(0.02), out=_scratch("c_ss", sub))
    foot = np.multiply(ss, ss, out=a)
    np.divide(f32(k * pix / (TEX_FEATURE / 6.0)), foot, out=foot)
    foot *= foot
    foot += f32(1.0)
    fade = np.multiply(ss, f32(1.0 / math.sin(math.radians(config.cloud_fade_deg))), out=b)
    np.clip(fade, f32(0.0), f32(1.0), out=fade)
    np.multiply(fade, fade, out=qx)  # smoothstep: t^2 (3 - 2t)
    np.multiply(fade, f32(-2.0), out=fade)
    fade += f32(3.0)
    fade *= qx
    fade /= foot
    mean_alpha = f32(min(1.0, config.cloud_cover * 1.15))
    alpha -= mean_alpha  # alpha = mean + (alpha - mean) * fade, 0 where the ray goes down
    alpha *= fade
    alpha += mean_alpha
    alpha *= above[sl]
    thick -= f32(0.5)  # thick = 0.5 + (thick - 0.5) * fade
    thick *= fade
    thick += f32(0.5)
    # Silver lining near the sun: 0.5 * glow * halo(angle) * (1 - thick).
    lining = np.take(lut["halo"], i_a[sl], out=_scratch("c_lining", sub))
    np.subtract(f32(1.0), thick, out=qx)
    lining *= qx
    lining *= f32(0.5 * config.sun_glow)
    # With the haze band applied last, out = H (1 - keep) + keep * gain * colour + 0.5 (H = haze * gain), so
    # mixing in the cloud colour gives val += alpha * (0.5 + H - val) + alpha * keep * gain * (cloud - haze).
    ka = np.multiply(keep_gain[sl], alpha, out=_scratch("c_ka", sub))
    gain = 255.0 * config.brightness
    for c in range(3):
        lit, shadow = f32(config.cloud_rgb[c]), f32(config.cloud_shadow_rgb[c])
        haze = f32(config.haze_rgb[c])
        v = val[c][sl]
        np.subtract(f32(0.5 + config.haze_rgb[c] * gain), v, out=qy)
        qy *= alpha
        v += qy
        cloud = np.multiply(thick, shadow - lit, out=qx)  # lit + (shadow - lit) * thick + sun * lining
        cloud += lit - haze
        cloud += np.multiply(lining, f32(config.sun_rgb[c]), out=qy)
        cloud *= ka
        v += cloud


def composite(rgb: np.ndarray, seg: np.ndarray, sky: np.ndarray) -> np.ndarray:
    """Pixels where ``seg == -1`` (nothing drawn) take the sky; returns a new (h, w, 3) uint8.

    ``rgb`` may be RGB or RGBA (alpha is dropped); ``seg`` is PyBullet's segmentation mask of
    the same height and width; ``sky`` is :func:`sky_image` of the same region and size.
    """
    rgb = np.asarray(rgb)
    seg = np.asarray(seg)
    sky = np.asarray(sky)
    if rgb.ndim != 3 or rgb.shape[2] not in (3, 4):
        raise ValueError(f"rgb: shape {rgb.shape} not allowed; expected (h, w, 3) or (h, w, 4)")
    h, w = rgb.shape[:2]
    if seg.shape != (h, w):
        raise ValueError(f"seg: shape {seg.shape} does not match rgb's (h, w) = {(h, w)}")
    if sky.shape != (h, w, 3):
        raise ValueError(f"sky: shape {sky.shape} does not match rgb's (h, w, 3) = {(h, w, 3)}")
    out = np.array(rgb[..., :3], dtype=np.uint8, copy=True)
    mask = seg == -1
    out[mask] = sky[mask]
    return out
