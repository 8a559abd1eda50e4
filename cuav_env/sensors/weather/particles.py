"""Rain streaks and snow flakes: a volume of falling particles in front of the lens (exact for ROIs)."""

from __future__ import annotations

import functools
import math

import numpy as np

from cuav_env.sensors.weather.config import ParticleConfig, SnowConfig
from cuav_env.sensors.weather.hashing import STREAM_RAIN, STREAM_SNOW, hash_key, hash_u01
from cuav_env.sensors.weather.image import Place, check_depth, check_frame_seed, check_image, place, planar, to_u8


@functools.lru_cache(maxsize=8)  # the full frame and every ROI of a frame share one state
def _particle_state(cfg: ParticleConfig, key: int, frame: int, aspect: float) -> dict[str, np.ndarray]:
    """Positions (frame-height units) and looks of every particle of the volume at ``frame``.

    Depends only on (cfg, key, frame, aspect), never on the region being drawn.
    """
    n = cfg.count
    idx = np.arange(n, dtype=np.uint64)
    u = [hash_u01(hash_key(key, k), idx) for k in range(6)]
    depth = cfg.near_m + (cfg.far_m - cfg.near_m) * u[0]
    p = cfg.near_m / depth  # apparent-size factor (1 at near_m)
    speed = cfg.speed_near * p * (0.8 + 0.4 * u[1])  # frame heights per frame
    tanw = math.tan(math.radians(cfg.wind_deg))
    radius = 0.5 * cfg.size_near * p
    streak = cfg.streak * speed
    m = 0.5 * cfg.size_near + cfg.streak * cfg.speed_near * 1.2 * math.hypot(1.0, tanw) + 0.01
    span = 1.0 + 2.0 * m
    yy = u[2] * span + speed * frame  # distance fallen since the population started
    cycle = np.floor(yy / span)
    y = yy - cycle * span - m
    # Each time a particle wraps it re-enters at a new horizontal position.
    cyc_key = (idx << np.uint64(32)) | cycle.astype(np.uint64)
    drift = span * tanw
    lo, hi = -m - max(0.0, drift), aspect + m - min(0.0, drift)
    x = lo + (hi - lo) * hash_u01(hash_key(key, 99), cyc_key) + (y + m) * tanw
    if cfg.wobble > 0.0:
        x = x + cfg.wobble * p * np.sin(2.0 * math.pi * (frame * (0.01 + 0.02 * u[3]) + u[4]))
    alpha = cfg.opacity * (0.35 + 0.65 * p) * (0.7 + 0.3 * u[5])
    out = {"x": x, "y": y, "dx": -streak * tanw, "dy": -streak, "r": radius, "alpha": alpha, "depth": depth}
    for a in out.values():
        a.setflags(write=False)  # cached: shared between calls
    return out


def draw_particles(
    img: np.ndarray, depth: np.ndarray | None, pl: Place, cfg: ParticleConfig, key: int, frame: int
) -> None:
    """Composite the particles over float32 planar ``img`` (3, h, w) in place (exact for ROIs)."""
    if cfg.count == 0:
        return
    st = _particle_state(cfg, key, frame, pl.full_w / pl.full_h)
    H = float(pl.full_h)
    # Segment A -> B in full-resolution pixels (B = current position, A = start of exposure).
    bx, by = st["x"] * H, st["y"] * H
    ax, ay = bx + st["dx"] * H, by + st["dy"] * H
    r = st["r"] * H
    pix = max(pl.sx, pl.sy)
    r_eff = np.maximum(r, 0.5 * pix)  # thinner than a pixel: draw one pixel wide, fainter
    seg_len = np.hypot(bx - ax, by - ay)
    cover = (r / r_eff) * ((seg_len + 2.0 * r) / (seg_len + 2.0 * r_eff))
    soft = np.maximum(pix, cfg.softness * r_eff)
    reach = r_eff + soft
    # Bounding boxes in output-pixel indices: centres u_j = x0 + (j + 0.5) sx inside [lo, hi].
    j0 = np.ceil((np.minimum(ax, bx) - reach - pl.x0) / pl.sx - 0.5).astype(np.int64)
    j1 = np.floor((np.maximum(ax, bx) + reach - pl.x0) / pl.sx - 0.5).astype(np.int64)
    i0 = np.ceil((np.minimum(ay, by) - reach - pl.y0) / pl.sy - 0.5).astype(np.int64)
    i1 = np.floor((np.maximum(ay, by) + reach - pl.y0) / pl.sy - 0.5).astype(np.int64)
    j0, i0 = np.maximum(j0, 0), np.maximum(i0, 0)
    j1, i1 = np.minimum(j1, pl.w - 1), np.minimum(i1, pl.h - 1)
    nw, nh = j1 - j0 + 1, i1 - i0 + 1
    keep = (nw > 0) & (nh > 0) & (st["alpha"] * cover > 1e-4)
    if not keep.any():
        return
    sel = np.flatnonzero(keep)
    counts = (nw[sel] * nh[sel]).astype(np.int64)
    pid = np.repeat(sel, counts)  # pairs (particle, pixel), particle-major, in particle order
    start = np.repeat(np.cumsum(counts) - counts, counts)
    local = np.arange(pid.size, dtype=np.int64) - start
    jj = j0[pid] + local % nw[pid]
    ii = i0[pid] + local // nw[pid]
    px = pl.x0 + (jj + 0.5) * pl.sx
    py = pl.y0 + (ii + 0.5) * pl.sy
    # Distance from the pixel centre to the segment.
    ex, ey = (bx - ax)[pid], (by - ay)[pid]
    wx, wy = px - ax[pid], py - ay[pid]
    ee = ex * ex + ey * ey
    t = np.where(ee > 0.0, (wx * ex + wy * ey) / np.where(ee > 0.0, ee, 1.0), 0.0)
    t = np.clip(t, 0.0, 1.0)
    qx, qy = wx - t * ex, wy - t * ey
    dist = np.sqrt(qx * qx + qy * qy)
    edge = np.clip(0.5 + (r_eff[pid] - dist) / soft[pid], 0.0, 1.0)
    a = (st["alpha"] * cover)[pid] * (edge * edge * (3.0 - 2.0 * edge))
    flat = ii * pl.w + jj
    if depth is not None:  # hidden behind nearer scene geometry
        a = np.where(depth.ravel()[flat] < st["depth"][pid], 0.0, a)
    trans = np.ones(pl.h * pl.w, dtype=np.float32)
    np.multiply.at(trans, flat, (1.0 - a).astype(np.float32))  # in pair order: particles in index order
    trans = trans.reshape(pl.h, pl.w)
    for c in range(3):
        col = np.float32(cfg.color_rgb[c] * 255.0)
        ch = img[c]
        ch -= col
        ch *= trans
        ch += col


def apply_particles(
    image: np.ndarray,
    depth_m: np.ndarray | None,
    x0: int,
    y0: int,
    full_w: int,
    full_h: int,
    frame_index: int,
    config: ParticleConfig,
    seed: int,
    *,
    x1: float | None = None,
    y1: float | None = None,
) -> np.ndarray:
    """Rain streaks or snow flakes (by the config's class) for frame ``frame_index``. Exact for ROIs.

    ``depth_m`` (range in metres, inf for sky; optional) hides particles behind nearer geometry.
    """
    image = check_image(image)
    check_frame_seed(frame_index, seed)
    pl = place(image, x0, y0, full_w, full_h, x1, y1)
    depth = check_depth(depth_m, image.shape[:2])
    img = planar(image)
    stream = STREAM_SNOW if isinstance(config, SnowConfig) else STREAM_RAIN
    draw_particles(img, depth, pl, config, hash_key(seed, stream), int(frame_index))
    return to_u8(img)
