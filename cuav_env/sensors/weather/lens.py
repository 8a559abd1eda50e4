"""Water drops on the lens: defocused, refracting blobs that persist over frames (exact for ROIs)."""

from __future__ import annotations

import functools
import math

import numpy as np

from cuav_env.sensors.weather.config import LensDropsConfig
from cuav_env.sensors.weather.hashing import STREAM_DROPS, hash_key, hash_u01
from cuav_env.sensors.weather.image import Place, check_frame_seed, check_image, place, planar, to_u8


@functools.lru_cache(maxsize=8)
def _drops_state(cfg: LensDropsConfig, key: int, frame: int, aspect: float) -> dict[str, np.ndarray]:
    """Centre (frame-height units), radius and envelope of each slot's current drop."""
    n = cfg.count
    slot = np.arange(n, dtype=np.uint64)
    life = cfg.lifetime_frames * (0.6 + 0.8 * hash_u01(hash_key(key, 1), slot))
    phase = hash_u01(hash_key(key, 2), slot)
    tt = frame / life + phase
    cycle = np.floor(tt)
    age = tt - cycle  # 0 -> 1 over the drop's life
    ck = (slot << np.uint64(32)) | cycle.astype(np.uint64)
    x = hash_u01(hash_key(key, 3), ck) * aspect
    y = hash_u01(hash_key(key, 4), ck) * (1.0 + cfg.slide) - cfg.slide + cfg.slide * age
    r = cfg.radius_min + (cfg.radius_max - cfg.radius_min) * hash_u01(hash_key(key, 5), ck) ** 2
    env = np.clip(np.minimum(age / 0.05, (1.0 - age) / 0.15), 0.0, 1.0)
    out = {"x": x, "y": y, "r": r, "env": env}
    for a in out.values():
        a.setflags(write=False)  # cached: shared between calls
    return out


def draw_drops(img: np.ndarray, pl: Place, cfg: LensDropsConfig, key: int, frame: int) -> None:
    """Composite the drops over float32 planar ``img`` (3, h, w) in place (exact for ROIs)."""
    if cfg.count == 0:
        return
    st = _drops_state(cfg, key, frame, pl.full_w / pl.full_h)
    H = float(pl.full_h)
    u_all, v_all = pl.u(), pl.v()
    for k in range(cfg.count):  # in slot order, so overlapping drops compose identically
        if st["env"][k] <= 0.0:
            continue
        cx, cy, r = st["x"][k] * H, st["y"][k] * H, st["r"][k] * H
        j0 = max(0, math.ceil((cx - r - pl.x0) / pl.sx - 0.5))
        j1 = min(pl.w - 1, math.floor((cx + r - pl.x0) / pl.sx - 0.5))
        i0 = max(0, math.ceil((cy - r - pl.y0) / pl.sy - 0.5))
        i1 = min(pl.h - 1, math.floor((cy + r - pl.y0) / pl.sy - 0.5))
        if j1 < j0 or i1 < i0:
            continue
        du = (u_all[j0:j1 + 1] - cx) / r
        dv = (v_all[i0:i1 + 1] - cy) / r
        rho = np.sqrt(dv[:, None] ** 2 + du[None, :] ** 2)
        inside = np.clip((1.0 - rho) / 0.15, 0.0, 1.0)
        inside = inside * inside * (3.0 - 2.0 * inside)  # soft (defocused) edge
        env = st["env"][k]
        # Blend toward the refracted (bright, blurred) view, stronger toward the centre.
        mix = (cfg.opacity * env * inside * (1.0 - 0.3 * rho * rho)).astype(np.float32)
        ring = np.clip(1.0 - np.abs(rho - 0.82) / 0.16, 0.0, 1.0)
        dark = (1.0 - cfg.rim * env * ring * inside).astype(np.float32)
        hx = du[None, :] + 0.35
        hy = dv[:, None] + 0.4
        hl = np.clip(1.0 - np.sqrt(hx * hx + hy * hy) / 0.22, 0.0, 1.0)
        glint = (cfg.highlight * env * 255.0 * hl * hl).astype(np.float32)
        for c in range(3):
            patch = img[c, i0:i1 + 1, j0:j1 + 1]
            patch += (np.float32(cfg.tint_rgb[c] * 255.0) - patch) * mix
            patch *= dark
            patch += glint


def apply_lens_drops(
    image: np.ndarray,
    x0: int,
    y0: int,
    full_w: int,
    full_h: int,
    frame_index: int,
    config: LensDropsConfig,
    seed: int,
    *,
    x1: float | None = None,
    y1: float | None = None,
) -> np.ndarray:
    """Drops on the lens for frame ``frame_index`` (they persist over frames). Exact for ROIs."""
    image = check_image(image)
    check_frame_seed(frame_index, seed)
    pl = place(image, x0, y0, full_w, full_h, x1, y1)
    img = planar(image)
    draw_drops(img, pl, config, hash_key(seed, STREAM_DROPS), int(frame_index))
    return to_u8(img)
