"""Precomputed parts of the sky: the cloud texture (a periodic Gaussian random field) and the 1-D
look-up tables of everything that depends only on elevation, on the angle to the sun or on the
cloud-noise value. The bin counts here are also the renderer's index scales."""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np

from cuav_env.sensors.sky.config import SkyConfig

TEX_SIZE = 512  # cloud texture side (texels); a power of two (wrapping uses a bit mask)
TEX_FEATURE = 48.0  # texels per `cloud_scale_m`


@functools.lru_cache(maxsize=16)
def cloud_texture(seed: int, roughness: float) -> tuple[np.ndarray, np.ndarray]:
    """Periodic zero-mean, unit-variance Gaussian field (N x N float32) and its sorted values."""
    n = TEX_SIZE
    rng = np.random.default_rng([int(seed), 0x5C1E5])
    white = rng.standard_normal((n, n))
    k = np.sqrt(np.fft.fftfreq(n)[:, None] ** 2 + np.fft.rfftfreq(n)[None, :] ** 2) * n  # cycles per tile
    k0 = n / TEX_FEATURE  # dominant feature: `TEX_FEATURE` texels
    amp = (1.0 + (k / k0) ** 2) ** (-roughness / 4.0)  # power spectrum ~ k^-roughness above k0
    amp[0, 0] = 0.0
    field = np.fft.irfft2(np.fft.rfft2(white) * amp, s=(n, n))
    field = np.ascontiguousarray((field - field.mean()) / field.std(), dtype=np.float32)
    return field, np.sort(field.ravel())


def _smooth(t: np.ndarray) -> np.ndarray:
    """Smoothstep of ``t`` clipped to [0, 1]."""
    t = np.clip(t, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


NS = 4096  # bins of the sin(elevation) look-up tables over [-1, 1]
NA = 4096  # bins of the sun look-up tables over sqrt(1 - cos angle) in [0, sqrt 2]


@functools.lru_cache(maxsize=32)
def sky_luts(config: SkyConfig) -> dict[str, Any]:
    """1-D tables of everything that depends only on elevation or on the angle to the sun."""
    s = np.linspace(-1.0, 1.0, NS + 1)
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
    t = np.linspace(0.0, math.sqrt(2.0), NA + 1)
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


NN = 4096  # bins of the cloud-shape look-up tables over the noise value in [-NOISE_MAX, NOISE_MAX]
NOISE_MAX = 6.0


@functools.lru_cache(maxsize=32)
def cloud_luts(config: SkyConfig, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Cloud opacity and thickness as functions of the noise value (tables over `NN` bins)."""
    _, sorted_vals = cloud_texture(seed, float(config.cloud_roughness))
    cover, soft = config.cloud_cover, config.cloud_softness
    q = min(int((1.0 - cover) * sorted_vals.size), sorted_vals.size - 1)
    thr = -4.0 if cover >= 1.0 else float(sorted_vals[q])
    n = np.linspace(-NOISE_MAX, NOISE_MAX, NN + 1)
    alpha = _smooth((n - thr) / soft)
    lo = thr + 0.5 * soft  # thickness grows from just inside the edge to the top of the noise range
    hi = max(lo + 1.0, 2.5)
    thick = _smooth((n - lo) / (hi - lo))
    return alpha.astype(np.float32), thick.astype(np.float32)
