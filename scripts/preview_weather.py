"""Preview every weather preset on a synthetic scene, as one PNG grid.

The scene is built without PyBullet: the procedural sky (``cuav_env.sensors.sky``), a grey
checkered ground plane seen from 40 m up (its range image feeds the fog), and two dark
"drone" blobs (a near one ~24 px wide and a far one ~8 px wide). Each row is one weather
preset: the full frame rendered at display resolution (960 x 540 of a 1920 x 1080 camera),
then the ROI around the near drone rendered at native resolution on its own (zoomed 4x),
at two frames, so streaks/flakes moving and drops persisting are visible.

    .venv/bin/python scripts/preview_weather.py --out runs/preview_weather.png
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import cv2
import numpy as np

from cuav_env.sensors.sky import SkyConfig, composite, ray_directions, sky_image
from cuav_env.sensors.weather import SensorConfig, WeatherConfig, apply_weather

W, H = 1920, 1080
HFOV_DEG = 82.0
CAM_HEIGHT_M = 40.0
SKY_FOR_WEATHER = {"clear": "cloudy", "sunny": "clear", "rainy": "overcast", "snowy": "overcast",
                   "foggy": "overcast"}
DRONES = [  # (centre u, centre v, width px, height px, range m) in full-resolution pixels
    (1100.0, 420.0, 24.0, 10.0, 60.0),
    (700.0, 470.0, 8.0, 4.0, 150.0),
]
ROI = (1040, 380, 1160, 460)


def camera_rotation(yaw: float, pitch: float) -> np.ndarray:
    """Camera-to-world rotation for a level camera looking along ``yaw`` (ENU), pitched up by ``pitch``."""
    fwd = np.array([math.cos(pitch) * math.cos(yaw), math.cos(pitch) * math.sin(yaw), math.sin(pitch)])
    right = np.array([math.sin(yaw), -math.cos(yaw), 0.0])
    down = np.cross(fwd, right)
    return np.stack([right, down, fwd], axis=1)


def render_scene(
    sky_cfg: SkyConfig, roi: tuple[int, int, int, int], out_size: tuple[int, int]
) -> tuple[np.ndarray, np.ndarray]:
    """RGB uint8 and range (m, inf for sky) of the synthetic scene over ``roi`` at ``out_size``."""
    f = (W / 2) / math.tan(math.radians(HFOV_DEG / 2))
    intr = (f, f, W / 2, H / 2)
    R = camera_rotation(math.radians(120.0), math.radians(4.0))
    d = ray_directions(R, intr, roi, out_size).astype(np.float64)
    w, h = out_size
    depth = np.full((h, w), np.inf, dtype=np.float32)
    seg = np.full((h, w), -1, dtype=np.int32)
    rgb = np.zeros((h, w, 3), dtype=np.uint8)
    down = d[..., 2] < -1e-4
    rng_m = np.where(down, CAM_HEIGHT_M / np.where(down, -d[..., 2], 1.0), np.inf)
    ground = down & (rng_m < 20000.0)
    gx, gy = rng_m * d[..., 0], rng_m * d[..., 1]
    checker = ((np.floor(np.where(ground, gx, 0) / 25.0) + np.floor(np.where(ground, gy, 0) / 25.0)) % 2)
    shade = 0.42 + 0.06 * checker
    rgb[ground] = (np.stack([shade * 0.95, shade, shade * 0.9], -1)[ground] * 255).astype(np.uint8)
    depth[ground] = rng_m[ground]
    seg[ground] = 0
    # Drones: dark ellipses at full-resolution pixel positions.
    x0, y0, x1, y1 = roi
    uu = x0 + (np.arange(w) + 0.5) * (x1 - x0) / w
    vv = y0 + (np.arange(h) + 0.5) * (y1 - y0) / h
    for cu, cv, bw, bh, r in DRONES:
        inside = ((uu[None, :] - cu) / (bw / 2)) ** 2 + ((vv[:, None] - cv) / (bh / 2)) ** 2 <= 1.0
        rgb[inside] = (30, 30, 34)
        depth[inside] = r
        seg[inside] = 1
    sky = sky_image(sky_cfg, R, intr, roi, out_size)
    return composite(rgb, seg, sky), depth


def label(img: np.ndarray, text: str) -> np.ndarray:
    """Draw ``text`` in the top-left corner (white on a dark box)."""
    out = img.copy()
    cv2.rectangle(out, (0, 0), (8 + 9 * len(text), 22), (0, 0, 0), -1)
    cv2.putText(out, text, (4, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
    return out


def main() -> None:
    """Render the grid and write it to ``--out``."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=Path("runs/preview_weather.png"))
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--sensor", default="default", help="SensorConfig preset (ideal, default, poor)")
    args = ap.parse_args()
    sensor = SensorConfig.preset(args.sensor)
    disp = (960, 540)
    rw, rh = ROI[2] - ROI[0], ROI[3] - ROI[1]
    rows = []
    for name in ("clear", "sunny", "rainy", "snowy", "foggy"):
        cfg = WeatherConfig.preset(name)
        sky_cfg = SkyConfig.preset(SKY_FOR_WEATHER[name])
        full, full_depth = render_scene(sky_cfg, (0, 0, W, H), disp)
        t = time.perf_counter()
        full_w = apply_weather(full, full_depth, 0, 0, W, H, 0, cfg, args.seed, x1=W, y1=H, sensor=sensor)
        ms_full = (time.perf_counter() - t) * 1e3
        roi_img, roi_depth = render_scene(sky_cfg, ROI, (rw, rh))
        title = f"{name}  (sky: {SKY_FOR_WEATHER[name]}, {ms_full:.1f} ms at {disp[0]}x{disp[1]})"
        tiles = [label(full_w, title)]
        for frame in (0, 3):
            out = apply_weather(roi_img, roi_depth, ROI[0], ROI[1], W, H, frame, cfg, args.seed,
                                sensor=sensor)
            big = cv2.resize(out, (rw * 4, rh * 4), interpolation=cv2.INTER_NEAREST)
            pad = np.zeros((disp[1], rw * 4, 3), dtype=np.uint8)
            pad[: rh * 4] = big
            tiles.append(label(pad, f"ROI {rw}x{rh} at native res, frame {frame} (x4)"))
        rows.append(np.concatenate(tiles, axis=1))
    grid = np.concatenate(rows, axis=0)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(args.out), cv2.cvtColor(grid, cv2.COLOR_RGB2BGR))
    print(f"wrote {args.out} ({grid.shape[1]}x{grid.shape[0]})")


if __name__ == "__main__":
    main()
