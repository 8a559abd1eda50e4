"""All the weather (and optionally the sensor effects) in one pass: :func:`apply_weather`."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from cuav_env.sensors.weather.config import SensorConfig, WeatherConfig
from cuav_env.sensors.weather.fog_color import add_fog, shift_color
from cuav_env.sensors.weather.hashing import STREAM_DROPS, STREAM_NOISE, STREAM_RAIN, STREAM_SNOW, hash_key
from cuav_env.sensors.weather.image import check_depth, check_frame_seed, check_image, place, planar, to_u8
from cuav_env.sensors.weather.lens import draw_drops
from cuav_env.sensors.weather.particles import draw_particles
from cuav_env.sensors.weather.sensor import blur_planar, finish_sensor


def apply_weather(
    image: np.ndarray,
    depth_m: np.ndarray | None,
    x0: int,
    y0: int,
    full_w: int,
    full_h: int,
    frame_index: int,
    config: WeatherConfig,
    seed: int,
    *,
    x1: float | None = None,
    y1: float | None = None,
    sensor: SensorConfig | None = None,
    blur_px: Sequence[float] = (0.0, 0.0),
) -> np.ndarray:
    """Apply the weather (and optionally the sensor effects) to an RGB uint8 image.

    ``image`` (h, w, 3) covers the full-frame rectangle ``[x0, x1) x [y0, y1)`` (default: its
    own size, i.e. rendered at full resolution); ``depth_m`` (h, w) is the range along each
    pixel's ray in metres, ``inf`` where nothing was drawn; it is required for fog and, when
    given, hides particles behind nearer geometry. ``blur_px`` is the image motion during the
    exposure in full-resolution pixels (used when ``sensor.motion_blur``). Returns a new
    uint8 image. Exact for ROIs without blur/JPEG; see :mod:`cuav_env.sensors.weather`.
    """
    if not isinstance(config, WeatherConfig):
        raise ValueError(f"config: expected a WeatherConfig, got {type(config).__name__}")
    if sensor is not None and not isinstance(sensor, SensorConfig):
        raise ValueError(f"sensor: expected a SensorConfig or None, got {type(sensor).__name__}")
    image = check_image(image)
    check_frame_seed(frame_index, seed)
    pl = place(image, x0, y0, full_w, full_h, x1, y1)
    depth = check_depth(depth_m, image.shape[:2])
    if config.fog is not None and depth is None:
        raise ValueError("depth_m: this weather has fog, which needs the range image (h, w) in metres")
    if sensor is None and config.is_identity():
        return image.copy()
    frame = int(frame_index)
    img = planar(image)
    shift_color(img, config.color)
    if config.fog is not None:
        add_fog(img, depth, config.fog)  # type: ignore[arg-type]
    if sensor is not None and sensor.motion_blur:
        if len(blur_px) != 2:
            raise ValueError(f"blur_px: {blur_px!r} must be (dx, dy) in full-resolution pixels")
        blur_planar(img, (float(blur_px[0]) / pl.sx, float(blur_px[1]) / pl.sy))
    if config.rain is not None:
        draw_particles(img, depth, pl, config.rain, hash_key(seed, STREAM_RAIN), frame)
    if config.snow is not None:
        draw_particles(img, depth, pl, config.snow, hash_key(seed, STREAM_SNOW), frame)
    if config.lens_drops is not None:
        draw_drops(img, pl, config.lens_drops, hash_key(seed, STREAM_DROPS), frame)
    if sensor is None:
        return to_u8(img)
    return finish_sensor(img, pl, sensor, hash_key(seed, STREAM_NOISE, frame))
