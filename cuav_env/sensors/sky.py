"""Procedural sky background: elevation gradient, horizon haze, sun glow and clouds.

Everything here is a function of the *world direction of the pixel's ray* (and the config),
never of the camera position or of which part of the frame is being rendered. The camera
renders either the full frame or an ROI ``[y0:y1, x0:x1]`` of it; :func:`sky_image` takes the
ROI in full-resolution pixels, so the sky of an ROI rendered at its native size is exactly
(bit for bit) the crop of the full-frame sky. A full frame rendered at a lower resolution
(``out_size`` smaller than the ROI) samples the same directions at the centres of its
coarser pixels, so it looks the same at any resolution.

Exactness: per-pixel arithmetic is elementwise numpy float32 using only ``+ - * /``,
``sqrt``, ``floor`` and table look-ups (no transcendental functions, whose SIMD and scalar
code paths could round differently), plus ``cv2.remap`` for the bilinear cloud look-up
(each output pixel computed from its own coordinates; tested), so a pixel's value does not
depend on the extent of the image it is part of.

Cost (2-core VM, median): 640 x 360 frame 4 ms clear / 7-9 ms with clouds; 40 x 30 ROI
0.1-0.25 ms; 1920 x 1080 32-64 ms.

Clouds are a periodic Gaussian random field (spectral synthesis, cached per seed) on a
horizontal layer at ``cloud_altitude_m``: a ray ``d`` meets it at ``h * (dx, dy) / dz``
(measured from the point under the camera, so the clouds move with the observer, like a
distant layer would; they depend on direction only). They fade toward the horizon into a
uniform band of their mean cover, which also hides the layer's aliasing there.

Typical use by the camera::

    sky = sky_image(cfg, R_wc, (fx, fy, cx, cy), roi=(x0, y0, x1, y1), out_size=(w, h))
    rgb = composite(rgb, seg, sky)          # pixels with seg == -1 get the sky
"""

from __future__ import annotations

import functools
import math
import threading
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from numpy.typing import ArrayLike

from perception.validation import Config, option

__all__ = ["SkyConfig", "composite", "ray_directions", "sky_image", "sun_direction"]

RGB = tuple[float, float, float]

_TEX_SIZE = 512  # cloud texture side (texels); a power of two (wrapping uses a bit mask)
_TEX_FEATURE = 48.0  # texels per `cloud_scale_m`


@dataclass(frozen=True)
class SkyConfig(Config):
    """Parameters of the procedural sky (colours are linear-ish RGB in [0, 1]).

    The sun's azimuth is measured in the world (ENU) x-y plane from east (+x) toward north
    (+y), like a yaw angle; elevation is above the horizon.
    """

    zenith_rgb: RGB = option((0.16, 0.36, 0.74), ge=0.0, le=1.0, length=3, doc="sky colour straight up")
    horizon_rgb: RGB = option((0.62, 0.76, 0.90), ge=0.0, le=1.0, length=3,
                              doc="sky colour just above the horizon")
    horizon_falloff: float = option(0.18, gt=0.0, le=10.0,
                                    doc="how fast the gradient reaches the zenith colour (sin elevation "
                                        "at which it is half way); small = deep blue down to the horizon")
    haze_rgb: RGB = option((0.80, 0.84, 0.88), ge=0.0, le=1.0, length=3,
                           doc="colour of the horizon haze band")
    haze_width_deg: float = option(3.0, gt=0.0, le=45.0, doc="half width of the horizon haze band (deg)")
    haze_strength: float = option(0.8, ge=0.0, le=1.0, doc="opacity of the haze band at the horizon")
    below_rgb: RGB = option((0.62, 0.64, 0.62), ge=0.0, le=1.0, length=3,
                            doc="haze colour for undrawn pixels well below the horizon")
    sun_azimuth_deg: float = option(135.0, ge=-360.0, le=360.0,
                                    doc="sun azimuth from east toward north (deg)")
    sun_elevation_deg: float = option(40.0, ge=-90.0, le=90.0, doc="sun elevation above the horizon (deg)")
    sun_rgb: RGB = option((1.0, 0.95, 0.85), ge=0.0, le=1.0, length=3, doc="colour of the sun and its glow")
    sun_radius_deg: float = option(0.6, gt=0.0, le=10.0, doc="apparent radius of the sun disk (deg)")
    sun_glow_deg: float = option(12.0, gt=0.0, le=90.0, doc="angular size of the glow around the sun (deg)")
    sun_glow: float = option(0.35, ge=0.0, le=2.0, doc="strength of the glow (added colour at the sun)")
    sun_disk: float = option(1.0, ge=0.0, le=2.0, doc="strength of the disk (0 hides it)")
    cloud_cover: float = option(0.35, ge=0.0, le=1.0, doc="fraction of the cloud layer covered (0 = none)")
    cloud_scale_m: float = option(1300.0, gt=0.0, doc="typical size of a cloud on the layer (m)")
    cloud_altitude_m: float = option(1500.0, gt=0.0, doc="height of the cloud layer above the camera (m)")
    cloud_softness: float = option(0.35, gt=0.0, le=5.0,
                                   doc="width of the cloud edge, in standard deviations of the noise")
    cloud_rgb: RGB = option((0.96, 0.96, 0.97), ge=0.0, le=1.0, length=3, doc="colour of lit cloud tops")
    cloud_shadow_rgb: RGB = option((0.62, 0.65, 0.70), ge=0.0, le=1.0, length=3,
                                   doc="colour of the thick parts of clouds")
    cloud_fade_deg: float = option(8.0, gt=0.0, le=45.0,
                                   doc="elevation below which the clouds fade into a uniform band (deg)")
    cloud_roughness: float = option(3.6, ge=1.0, le=5.0,
                                    doc="spectral slope of the cloud noise (higher = smoother clouds)")
    brightness: float = option(1.0, gt=0.0, le=4.0, doc="overall gain applied to the result")
    seed: int = option(0, ge=0, doc="seed of the cloud pattern")

    PRESETS = {
        "clear": {"cloud_cover": 0.0},
        "cloudy": {"cloud_cover": 0.5, "zenith_rgb": (0.22, 0.40, 0.72), "sun_glow": 0.25},
        "overcast": {
            "cloud_cover": 1.0, "zenith_rgb": (0.62, 0.64, 0.67), "horizon_rgb": (0.74, 0.75, 0.77),
            "haze_rgb": (0.78, 0.79, 0.80), "below_rgb": (0.58, 0.59, 0.60), "sun_glow": 0.08,
            "sun_disk": 0.0, "cloud_rgb": (0.80, 0.81, 0.83), "cloud_shadow_rgb": (0.55, 0.57, 0.60),
            "cloud_softness": 1.2, "cloud_scale_m": 1400.0,
        },
        "dusk": {
            "zenith_rgb": (0.10, 0.14, 0.34), "horizon_rgb": (0.96, 0.58, 0.32), "horizon_falloff": 0.10,
            "haze_rgb": (0.92, 0.66, 0.46), "below_rgb": (0.36, 0.30, 0.30), "sun_elevation_deg": 4.0,
            "sun_azimuth_deg": 180.0, "sun_rgb": (1.0, 0.62, 0.30), "sun_glow": 0.6, "sun_glow_deg": 18.0,
            "cloud_cover": 0.3, "cloud_rgb": (0.92, 0.62, 0.50), "cloud_shadow_rgb": (0.32, 0.26, 0.32),
            "brightness": 0.9,
        },
    }


def sun_direction(config: SkyConfig) -> np.ndarray:
    """Unit vector toward the sun in the world frame (ENU). Handy for aligning the scene light."""
    az = math.radians(config.sun_azimuth_deg)
    el = math.radians(config.sun_elevation_deg)
    return np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])


def _check_geometry(
    R_wc: ArrayLike, intrinsics: Sequence[float], roi: Sequence[int], out_size: Sequence[int] | None
) -> tuple[np.ndarray, tuple[float, float, float, float], tuple[int, int, int, int], tuple[int, int]]:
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


def _ray_terms(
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
    t = _ray_terms(R, intr, roi, size)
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
    R, intr, r, size = _check_geometry(R_wc, intrinsics, roi, out_size)
    dx, dy, dz = _rays(R, intr, r, size)
    inv = np.float32(1.0) / np.sqrt(dx * dx + dy * dy + dz * dz)
    return np.stack([dx * inv, dy * inv, dz * inv], axis=-1)


@functools.lru_cache(maxsize=16)
def _cloud_texture(seed: int, roughness: float) -> tuple[np.ndarray, np.ndarray]:
    """Periodic zero-mean, unit-variance Gaussian field (N x N float32) and its sorted values."""
    n = _TEX_SIZE
    rng = np.random.default_rng([int(seed), 0x5C1E5])
    white = rng.standard_normal((n, n))
    k = np.sqrt(np.fft.fftfreq(n)[:, None] ** 2 + np.fft.rfftfreq(n)[None, :] ** 2) * n  # cycles per tile
    k0 = n / _TEX_FEATURE  # dominant feature: `_TEX_FEATURE` texels
    amp = (1.0 + (k / k0) ** 2) ** (-roughness / 4.0)  # power spectrum ~ k^-roughness above k0
    amp[0, 0] = 0.0
    field = np.fft.irfft2(np.fft.rfft2(white) * amp, s=(n, n))
    field = np.ascontiguousarray((field - field.mean()) / field.std(), dtype=np.float32)
    return field, np.sort(field.ravel())


def _smooth(t: np.ndarray) -> np.ndarray:
    """Smoothstep of ``t`` clipped to [0, 1]."""
    t = np.clip(t, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


_NS = 4096  # bins of the sin(elevation) look-up tables over [-1, 1]
_NA = 4096  # bins of the sun look-up tables over sqrt(1 - cos angle) in [0, sqrt 2]


@functools.lru_cache(maxsize=32)
def _luts(config: SkyConfig) -> dict[str, Any]:
    """1-D tables of everything that depends only on elevation or on the angle to the sun."""
    s = np.linspace(-1.0, 1.0, _NS + 1)
    h0 = config.horizon_falloff
    up = np.maximum(s, 0.0)
    down = np.maximum(-s, 0.0)
    g_up = (up * (1.0 + h0) / (up + h0))[:, None]
    g_down = (down * 1.25 / (down + 0.25))[:, None]
    zen, hor, haze, below = (np.asarray(c, dtype=np.float64) for c in
                             (config.zenith_rgb, config.horizon_rgb, config.haze_rgb, config.below_rgb))
    base = np.where((s >= 0.0)[:, None], hor + (zen - hor) * g_up, haze + (below - haze) * g_down)
    sw = s / math.sin(math.radians(config.haze_width_deg))
    keep = 1.0 - config.haze_strength / (1.0 + sw * sw)  # fraction surviving the haze band
    gain = 255.0 * config.brightness
    final = (haze + (base - haze) * keep[:, None]) * gain + 0.5  # output value before the sun
    t = np.linspace(0.0, math.sqrt(2.0), _NA + 1)
    one_minus_cos = t * t
    halo = 1.0 / (1.0 + one_minus_cos / (1.0 - math.cos(math.radians(config.sun_glow_deg))))
    halo = halo * halo
    x_disk = one_minus_cos / (1.0 - math.cos(math.radians(config.sun_radius_deg)))
    disk = np.clip((1.0 - x_disk) * 3.0, 0.0, 1.0)
    f32 = np.float32
    return {
        "base": [np.ascontiguousarray(base[:, c], dtype=f32) for c in range(3)],
        "final": [np.ascontiguousarray(final[:, c], dtype=f32) for c in range(3)],
        "keep_gain": (keep * gain).astype(f32),
        "sun": (config.sun_glow * halo + config.sun_disk * disk).astype(f32),
        "halo": halo.astype(f32),
    }


_NN = 4096  # bins of the cloud-shape look-up tables over the noise value in [-_NOISE_MAX, _NOISE_MAX]
_NOISE_MAX = 6.0


@functools.lru_cache(maxsize=32)
def _cloud_luts(config: SkyConfig, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Cloud opacity and thickness as functions of the noise value (tables over `_NN` bins)."""
    _, sorted_vals = _cloud_texture(seed, float(config.cloud_roughness))
    cover, soft = config.cloud_cover, config.cloud_softness
    q = min(int((1.0 - cover) * sorted_vals.size), sorted_vals.size - 1)
    thr = -4.0 if cover >= 1.0 else float(sorted_vals[q])
    n = np.linspace(-_NOISE_MAX, _NOISE_MAX, _NN + 1)
    alpha = _smooth((n - thr) / soft)
    lo = thr + 0.5 * soft  # thickness grows from just inside the edge to the top of the noise range
    hi = max(lo + 1.0, 2.5)
    thick = _smooth((n - lo) / (hi - lo))
    return alpha.astype(np.float32), thick.astype(np.float32)


_CHUNK_PIXELS = 65536  # rows are processed in blocks of about this many pixels


class _Scratch(threading.local):
    """Per-thread reusable work buffers, so a render allocates (and page-faults) almost nothing.

    A buffer is a temporary: valid until the next request under the same name. Requests above
    ``max_keep`` elements get a fresh array (not kept), which bounds the memory held.
    """

    def __init__(self, max_keep: int = 1 << 20) -> None:
        self.bufs: dict[tuple[str, Any], np.ndarray] = {}
        self.max_keep = max_keep

    def __call__(self, name: str, shape: tuple[int, ...], dtype: Any = np.float32) -> np.ndarray:
        n = math.prod(shape)
        if n > self.max_keep:
            return np.empty(shape, dtype=dtype)
        key = (name, np.dtype(dtype))
        buf = self.bufs.get(key)
        if buf is None or buf.size < n:
            buf = np.empty(max(n, min(_CHUNK_PIXELS, self.max_keep)), dtype=dtype)
            self.bufs[key] = buf
        return buf[:n].reshape(shape)


_scratch = _Scratch()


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
    R, intr, r, size = _check_geometry(R_wc, intrinsics, roi, out_size)
    seed = config.seed if seed is None else seed
    if not isinstance(seed, int | np.integer) or isinstance(seed, bool) or seed < 0:
        raise ValueError(f"seed: {seed!r} must be a non-negative integer")
    terms = _ray_terms(R, intr, r, size)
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
    """Sky for a block of rows into ``out`` (hb, w, 3) uint8; ``terms`` as from `_ray_terms`.

    Written with in-place operations on reusable buffers: the per-pixel arithmetic is the
    same as the plain expressions in the comments, only without temporaries.
    """
    f32 = np.float32
    hb, w = out.shape[:2]
    sh = (hb, w)
    lut = _luts(config)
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
    tmp *= f32(_NS / 2)
    tmp += f32(0.5)
    i_s = _scratch("i_s", sh, np.intp)
    np.copyto(i_s, tmp, casting="unsafe")
    # i_a = round(sqrt(max(1 - cos(angle to sun), 0)) * NA/sqrt2), as sqrt(max(K2 - K2 cos, 0))
    k2 = _NA * _NA / 2.0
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
    np.minimum(cos, f32(_NA), out=cos)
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
    lut = _luts(config)
    tex, _ = _cloud_texture(seed, float(config.cloud_roughness))
    alpha_lut, thick_lut = _cloud_luts(config, seed)
    n = _TEX_SIZE
    sub = (sl[0].stop - sl[0].start, sl[1].stop - sl[1].start)
    a = _scratch("c_a", sub)
    b = _scratch("c_b", sub)
    # Texel coordinates where the ray meets the layer: q = (dx, dy) * k / max(dz, 0.02 |d|).
    k = config.cloud_altitude_m / config.cloud_scale_m * _TEX_FEATURE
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
    np.clip(noise, f32(-_NOISE_MAX), f32(_NOISE_MAX), out=noise)
    noise += f32(_NOISE_MAX)
    noise *= f32(_NN / (2.0 * _NOISE_MAX))
    noise += f32(0.5)
    np.copyto(ix, noise, casting="unsafe")
    alpha = np.take(alpha_lut, ix, out=_scratch("c_alpha", sub))
    thick = np.take(thick_lut, ix, out=_scratch("c_thick", sub))
    # fade = smooth(ss / sin(fade)) / (1 + foot^2), ss = max(s, 0.02): toward the horizon, and
    # where one output pixel spans a good part of a cloud (k pix / ss^2 texels radially; a
    # cloud is _TEX_FEATURE texels), the clouds blend into a uniform band of the mean cover.
    ss = np.maximum(s[sl], f32(0.02), out=_scratch("c_ss", sub))
    foot = np.multiply(ss, ss, out=a)
    np.divide(f32(k * pix / (_TEX_FEATURE / 6.0)), foot, out=foot)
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
