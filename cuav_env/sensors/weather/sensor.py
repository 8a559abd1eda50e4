"""Camera sensor and codec effects: shot + read noise (exact for ROIs), motion blur and JPEG
(approximate for ROIs: render them with :func:`roi_margin` extra pixels)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import cv2
import numpy as np

from cuav_env.sensors.weather.config import SensorConfig
from cuav_env.sensors.weather.hashing import STREAM_NOISE, gauss_table, hash_key
from cuav_env.sensors.weather.image import Place, check_frame_seed, check_image, place, planar, scratch, to_u8

_JPEG_GRID = 16  # JPEG MCU size with 4:2:0 chroma subsampling (OpenCV's default)


def add_noise(img: np.ndarray, pl: Place, read: float, shot: float, key: int) -> None:
    """Signal-dependent Gaussian noise from a hash of (seed, frame, full-res pixel, channel).

    In place on float32 planar (3, h, w). One 64-bit hash per pixel gives three 16-bit
    fields, mapped to N(0, 1) through an inverse-CDF table.
    """
    if read == 0.0 and shot == 0.0:
        return
    u = np.floor(pl.u()).astype(np.uint64)
    v = np.floor(pl.v()).astype(np.uint64)
    h = scratch("hash", (pl.h, pl.w), np.uint64)
    np.bitwise_or((v << np.uint64(32))[:, None], u[None, :], out=h)
    h += np.uint64(key)
    tmp = scratch("hash_tmp", (pl.h, pl.w), np.uint64)
    for shift, mult in ((30, 0xBF58476D1CE4E5B9), (27, 0x94D049BB133111EB), (31, None)):  # splitmix64
        h ^= np.right_shift(h, np.uint64(shift), out=tmp)
        if mult is not None:
            h *= np.uint64(mult)
    table = gauss_table()
    f32 = np.float32
    # A lower-resolution image averages sx * sy sensor pixels: less noise per pixel.
    scale = f32(1.0 / math.sqrt(max(1.0, pl.sx * pl.sy)))
    idx = scratch("idx", h.shape, np.intp)
    z = scratch("z", h.shape)
    sigma = scratch("sigma", h.shape)
    fields = h.view(np.uint16).reshape(pl.h, pl.w, 4)  # four 16-bit fields per hash
    for c in range(3):
        np.copyto(idx, fields[..., c], casting="unsafe")
        np.take(table, idx, out=z)
        ch = img[c]
        np.maximum(ch, f32(0.0), out=sigma)  # sigma = sqrt(shot * value + read^2) * scale
        sigma *= f32(shot)
        sigma += f32(read * read)
        np.sqrt(sigma, out=sigma)
        sigma *= scale
        z *= sigma
        ch += z


def apply_noise(
    image: np.ndarray,
    x0: int,
    y0: int,
    full_w: int,
    full_h: int,
    frame_index: int,
    read_noise_dn: float,
    shot_noise_gain: float,
    seed: int,
    *,
    x1: float | None = None,
    y1: float | None = None,
) -> np.ndarray:
    """Shot + read noise, ``sigma^2 = read^2 + gain * value``; a pure function of (seed, frame,
    full-resolution pixel, channel), so exact for ROIs rendered at native resolution."""
    image = check_image(image)
    check_frame_seed(frame_index, seed)
    for name, val in (("read_noise_dn", read_noise_dn), ("shot_noise_gain", shot_noise_gain)):
        if not (isinstance(val, int | float) and math.isfinite(val) and val >= 0):
            raise ValueError(f"{name}: {val!r} must be a finite number >= 0")
    pl = place(image, x0, y0, full_w, full_h, x1, y1)
    img = planar(image)
    add_noise(img, pl, float(read_noise_dn), float(shot_noise_gain), hash_key(seed, STREAM_NOISE, frame_index))
    return to_u8(img)


def motion_blur_kernel(blur_px: Sequence[float]) -> np.ndarray:
    """Normalised linear motion-blur kernel (odd square, float32) for a blur vector (dx, dy) in pixels.

    The vector is the image motion during the exposure; the kernel spreads each point
    uniformly along it, centred, with bilinear weights (sub-pixel lengths allowed).
    """
    if len(blur_px) != 2 or not all(isinstance(b, int | float) and math.isfinite(b) for b in blur_px):
        raise ValueError(f"blur_px: {blur_px!r} must be two finite numbers (dx, dy) in pixels")
    bx, by = float(blur_px[0]), float(blur_px[1])
    rad = int(math.ceil(max(abs(bx), abs(by)) / 2.0)) + 1
    size = 2 * rad + 1
    n = max(2, int(math.ceil(2.0 * math.hypot(bx, by))) + 1)
    t = np.linspace(-0.5, 0.5, n)
    px, py = rad + t * bx, rad + t * by
    k = np.zeros((size, size), dtype=np.float64)
    fx, fy = np.floor(px).astype(int), np.floor(py).astype(int)
    ax, ay = px - fx, py - fy
    np.add.at(k, (fy, fx), (1 - ax) * (1 - ay))
    np.add.at(k, (fy, fx + 1), ax * (1 - ay))
    np.add.at(k, (fy + 1, fx), (1 - ax) * ay)
    np.add.at(k, (fy + 1, fx + 1), ax * ay)
    return (k / k.sum()).astype(np.float32)


def blur_planar(img: np.ndarray, blur_px: tuple[float, float]) -> None:
    """In place on float32 planar (3, h, w); no-op below half a pixel."""
    if math.hypot(*blur_px) < 0.5:
        return
    k = motion_blur_kernel(blur_px)
    for c in range(3):
        img[c] = cv2.filter2D(img[c], -1, k, borderType=cv2.BORDER_REFLECT_101)


def apply_motion_blur(image: np.ndarray, blur_px: Sequence[float]) -> np.ndarray:
    """Linear motion blur along the image-motion vector ``blur_px`` (pixels *of this image*).

    Approximate for ROIs: pixels within :func:`roi_margin` of the ROI border see the
    reflected border instead of the true neighbours.
    """
    img = check_image(image)
    k = motion_blur_kernel(blur_px)
    return cv2.filter2D(img, -1, k, borderType=cv2.BORDER_REFLECT_101)


def apply_jpeg(image: np.ndarray, quality: int, x0: int = 0, y0: int = 0) -> np.ndarray:
    """Encode to JPEG at ``quality`` (1-100) and decode (OpenCV / libjpeg, 4:2:0 chroma).

    The 16-pixel block grid is aligned with the full frame's: give the image's offset in the
    full frame (an ROI) and it is padded on the top/left so its blocks fall where the full
    frame's do. Approximate for ROIs (see :func:`roi_margin`).
    """
    img = check_image(image)
    if isinstance(quality, bool) or not isinstance(quality, int | np.integer) or not 1 <= quality <= 100:
        raise ValueError(f"quality: {quality!r} must be an integer in [1, 100]")
    px, py = int(x0) % _JPEG_GRID, int(y0) % _JPEG_GRID
    src = cv2.copyMakeBorder(img, py, 0, px, 0, cv2.BORDER_REPLICATE) if (px or py) else img
    bgr = cv2.cvtColor(src, cv2.COLOR_RGB2BGR)
    ok, buf = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:  # pragma: no cover - OpenCV failure, not a user error
        raise RuntimeError("cv2.imencode failed to encode JPEG")
    dec = cv2.cvtColor(cv2.imdecode(buf, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
    return np.ascontiguousarray(dec[py:, px:])


def roi_margin(sensor: SensorConfig | None, blur_px: Sequence[float] = (0.0, 0.0)) -> int:
    """Pixels to add on every side of an ROI so the approximate effects (blur, JPEG) match the
    full frame in the ROI proper; 0 when only exact effects are enabled."""
    m = 0
    if sensor is not None and sensor.motion_blur and math.hypot(*blur_px) >= 0.5:
        m += int(math.ceil(max(abs(blur_px[0]), abs(blur_px[1])) / 2.0)) + 1
    if sensor is not None and sensor.jpeg_quality is not None:
        m += _JPEG_GRID
    return m


def finish_sensor(img: np.ndarray, pl: Place, sensor: SensorConfig, key_noise: int) -> np.ndarray:
    """Noise in place on float32 planar ``img``, then to uint8 and through JPEG when configured."""
    add_noise(img, pl, sensor.read_noise_dn, sensor.shot_noise_gain, key_noise)
    out = to_u8(img)
    if sensor.jpeg_quality is not None:
        out = apply_jpeg(out, sensor.jpeg_quality, int(round(pl.x0)), int(round(pl.y0)))
    return out


def apply_sensor(
    image: np.ndarray,
    x0: int,
    y0: int,
    full_w: int,
    full_h: int,
    frame_index: int,
    config: SensorConfig,
    seed: int,
    *,
    blur_px: Sequence[float] = (0.0, 0.0),
    x1: float | None = None,
    y1: float | None = None,
) -> np.ndarray:
    """Sensor effects only: motion blur (``blur_px`` in full-resolution pixels), noise, JPEG."""
    if not isinstance(config, SensorConfig):
        raise ValueError(f"config: expected a SensorConfig, got {type(config).__name__}")
    image = check_image(image)
    check_frame_seed(frame_index, seed)
    pl = place(image, x0, y0, full_w, full_h, x1, y1)
    img = planar(image)
    if config.motion_blur:
        if len(blur_px) != 2:
            raise ValueError(f"blur_px: {blur_px!r} must be (dx, dy) in full-resolution pixels")
        blur_planar(img, (float(blur_px[0]) / pl.sx, float(blur_px[1]) / pl.sy))
    return finish_sensor(img, pl, config, hash_key(seed, STREAM_NOISE, frame_index))
