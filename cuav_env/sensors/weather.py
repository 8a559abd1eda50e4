"""Weather and sensor effects applied to rendered images, consistent between full frames and ROIs.

The camera renders either the full frame (``full_w x full_h`` pixels, e.g. 1920 x 1080) or an
ROI: the sub-rectangle ``[y0:y1, x0:x1]`` of that frame rendered on its own. Every effect
takes the image's place in the full frame (``x0, y0``, optionally ``x1, y1``) and is a
deterministic function of the seed, the frame index, the *full-resolution* pixel
coordinates and (for fog and particle occlusion) the range image, so that

    apply_weather(roi, depth[y0:y1, x0:x1], x0, y0, W, H, f, cfg, seed)
        == apply_weather(full, depth, 0, 0, W, H, f, cfg, seed)[y0:y1, x0:x1]

for the *exact* effects below. An image rendered at another resolution than the ROI it
covers (a 640 x 360 display frame of a 1920 x 1080 camera: ``x1=1920, y1=1080``) is
evaluated at the centres of its coarser pixels: positions and sizes are defined in
normalised full-frame units, so the effects look the same at any resolution.

Exact for ROIs (bit for bit, tested): colour shift, fog, rain / snow particles, lens drops,
sensor noise. Approximately equal: motion blur and JPEG need pixels outside the ROI. Render
the ROI with :func:`roi_margin` extra pixels on every side (``ceil(max|blur|/2) + 1`` for
the blur, plus 16 for JPEG), apply with the *expanded* ROI's ``x0, y0``, then crop the
margin away. JPEG blocks are then aligned with the full frame's 16-pixel grid (the image is
padded on the top/left to the grid); in our tests the cropped result then equals the full
frame's crop exactly for both effects, but only "within a level or two" is promised
(OpenCV switches to an FFT convolution for kernels of 11 px and more; libjpeg builds differ).

Per-pixel arithmetic is elementwise numpy on float32 (no OpenCV for those steps: its SIMD
and scalar code paths can round differently at row ends, which breaks ROI == crop).

Order inside :func:`apply_weather`: colour -> fog -> motion blur -> rain / snow -> lens drops
-> sensor noise -> JPEG (blur, noise and JPEG only with a :class:`SensorConfig`).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
from scipy.special import ndtri

from cuav_env.sensors.sky import _Scratch
from perception.validation import Config, ConfigError, option

__all__ = [
    "ColorConfig",
    "FogConfig",
    "LensDropsConfig",
    "ParticleConfig",
    "RainConfig",
    "SensorConfig",
    "SnowConfig",
    "WeatherConfig",
    "apply_color",
    "apply_fog",
    "apply_jpeg",
    "apply_lens_drops",
    "apply_motion_blur",
    "apply_noise",
    "apply_particles",
    "apply_sensor",
    "apply_weather",
    "motion_blur_kernel",
    "range_image",
    "roi_margin",
]

RGB = tuple[float, float, float]

# Independent random streams per effect.
_STREAM_RAIN, _STREAM_SNOW, _STREAM_DROPS, _STREAM_NOISE = 0x7A11, 0x5A0E, 0xD209, 0x9015E

_JPEG_GRID = 16  # JPEG MCU size with 4:2:0 chroma subsampling (OpenCV's default)

_scratch = _Scratch(max_keep=1 << 18)  # reusable per-pixel temporaries (images up to 262k px, <= ~12 MB)


# ----------------------------------------------------------------------------- configs


@dataclass(frozen=True)
class ColorConfig(Config):
    """Global brightness / colour change (overcast dimming, rainy desaturation, warm sun)."""

    brightness: float = option(1.0, gt=0.0, le=4.0, doc="gain on all channels")
    contrast: float = option(1.0, ge=0.0, le=4.0, doc="contrast about mid-grey (1 = unchanged)")
    saturation: float = option(1.0, ge=0.0, le=4.0, doc="0 = grey, 1 = unchanged")
    tint_rgb: RGB = option((1.0, 1.0, 1.0), ge=0.0, le=2.0, length=3, doc="per-channel gain")

    def is_identity(self) -> bool:
        """True when applying it changes nothing."""
        return (self.brightness == 1.0 and self.contrast == 1.0 and self.saturation == 1.0
                and self.tint_rgb == (1.0, 1.0, 1.0))


@dataclass(frozen=True)
class FogConfig(Config):
    """Koschmieder fog: ``out = in * T + fog * (1 - T)``, ``T = exp(-3.912 * range / visibility)``.

    The visibility is the meteorological one (range at which a black object keeps 2 % contrast).
    Ranges are clamped to ``max_range_m`` (``None``: no clamp; the sky, at infinite range,
    then takes the fog colour): a fog or haze layer of limited depth, which leaves some of
    the sky visible and keeps the horizon continuous between far ground and sky.
    """

    visibility_m: float = option(300.0, gt=0.0, doc="meteorological visibility (m)")
    color_rgb: RGB = option((0.78, 0.80, 0.82), ge=0.0, le=1.0, length=3, doc="colour of the fog")
    max_range_m: float | None = option(None, gt=0.0, doc="ranges are clamped to this (m); None = no clamp")


@dataclass(frozen=True)
class ParticleConfig(Config):
    """A volume of falling particles between ``near_m`` and ``far_m`` in front of the lens.

    Sizes and speeds are given for the nearest particles, in fractions of the frame height,
    and scale with ``near_m / depth``. Each particle is drawn as a soft capsule from where it
    was at the start of the exposure to where it is (the motion streak). Depths are uniform
    in [near_m, far_m]; particles are hidden behind scene geometry closer than themselves
    when a range image is given.
    """

    count: int = option(1500, ge=0, le=20000, doc="particles in the whole frame")
    near_m: float = option(0.5, gt=0.0, doc="depth of the nearest particles (m)")
    far_m: float = option(12.0, gt=0.0, doc="depth of the farthest particles (m)")
    size_near: float = option(0.004, gt=0.0, le=0.5, doc="diameter at near_m (fraction of frame height)")
    speed_near: float = option(0.15, ge=0.0, le=5.0,
                               doc="image motion at near_m (frame heights per frame)")
    streak: float = option(0.5, ge=0.0, le=4.0,
                           doc="streak length as a fraction of the motion in one frame (exposure/frame time)")
    wind_deg: float = option(8.0, ge=-80.0, le=80.0, doc="fall direction from the image vertical (deg)")
    wobble: float = option(0.0, ge=0.0, le=1.0, doc="lateral sway amplitude at near_m (frame heights)")
    opacity: float = option(0.45, ge=0.0, le=1.0, doc="opacity of the nearest particles")
    softness: float = option(0.3, ge=0.0, le=4.0, doc="edge blur as a fraction of the radius")
    color_rgb: RGB = option((0.86, 0.88, 0.91), ge=0.0, le=1.0, length=3, doc="particle colour")

    def validate(self) -> None:
        """far_m must exceed near_m."""
        if self.far_m <= self.near_m:
            raise ConfigError("far_m", f"{self.far_m!r} must be > near_m ({self.near_m!r})")


@dataclass(frozen=True)
class RainConfig(ParticleConfig):
    """Rain: thin, fast, faint streaks."""


@dataclass(frozen=True)
class SnowConfig(ParticleConfig):
    """Snow: large, slow, soft, swaying flakes (near ones can hide a small far target)."""

    count: int = option(1500, ge=0, le=20000, doc="particles in the whole frame")
    near_m: float = option(0.4, gt=0.0, doc="depth of the nearest particles (m)")
    far_m: float = option(15.0, gt=0.0, doc="depth of the farthest particles (m)")
    size_near: float = option(0.035, gt=0.0, le=0.5, doc="diameter at near_m (fraction of frame height)")
    speed_near: float = option(0.02, ge=0.0, le=5.0,
                               doc="image motion at near_m (frame heights per frame)")
    streak: float = option(0.5, ge=0.0, le=4.0,
                           doc="streak length as a fraction of the motion in one frame (exposure/frame time)")
    wind_deg: float = option(15.0, ge=-80.0, le=80.0, doc="fall direction from the image vertical (deg)")
    wobble: float = option(0.01, ge=0.0, le=1.0, doc="lateral sway amplitude at near_m (frame heights)")
    opacity: float = option(0.9, ge=0.0, le=1.0, doc="opacity of the nearest particles")
    softness: float = option(0.6, ge=0.0, le=4.0, doc="edge blur as a fraction of the radius")
    color_rgb: RGB = option((0.95, 0.96, 0.98), ge=0.0, le=1.0, length=3, doc="particle colour")


@dataclass(frozen=True)
class LensDropsConfig(Config):
    """Water drops sitting on the lens: defocused, refracting blobs that persist for a while.

    Each of ``count`` slots holds one drop at a time; a drop lives about ``lifetime_frames``
    frames (fading in, sliding down a little, fading out) and is then replaced by a new one
    elsewhere. The refracted view inside a drop is modelled as a blend toward ``tint_rgb``
    (the bright, blurred, inverted sky a real drop shows), a darker rim and a highlight;
    a pixel's value depends only on itself, which keeps ROIs exact.
    """

    count: int = option(6, ge=0, le=200, doc="drops on the lens at any time")
    radius_min: float = option(0.015, gt=0.0, le=0.5, doc="smallest radius (fraction of frame height)")
    radius_max: float = option(0.05, gt=0.0, le=0.5, doc="largest radius (fraction of frame height)")
    lifetime_frames: float = option(120.0, ge=1.0, doc="mean lifetime of a drop (frames)")
    slide: float = option(0.03, ge=0.0, le=1.0, doc="downward slide over a lifetime (frame heights)")
    opacity: float = option(0.7, ge=0.0, le=1.0, doc="blend toward the tint in the drop's centre")
    tint_rgb: RGB = option((0.78, 0.80, 0.84), ge=0.0, le=1.0, length=3, doc="colour seen through a drop")
    rim: float = option(0.25, ge=0.0, le=1.0, doc="darkening of the rim")
    highlight: float = option(0.25, ge=0.0, le=1.0, doc="strength of the specular highlight")

    def validate(self) -> None:
        """radius_max must be >= radius_min."""
        if self.radius_max < self.radius_min:
            raise ConfigError("radius_max",
                              f"{self.radius_max!r} must be >= radius_min ({self.radius_min!r})")


@dataclass(frozen=True)
class WeatherConfig(Config):
    """Image-space weather: colour shift, fog, rain, snow and drops on the lens.

    Presets: ``clear`` (no effect), ``sunny``, ``rainy``, ``snowy``, ``foggy``.
    """

    color: ColorConfig = option(default_factory=ColorConfig, doc="brightness / colour change")
    fog: FogConfig | None = option(None, doc="fog (None: none)")
    rain: RainConfig | None = option(None, doc="rain streaks (None: none)")
    snow: SnowConfig | None = option(None, doc="snow flakes (None: none)")
    lens_drops: LensDropsConfig | None = option(None, doc="drops on the lens (None: none)")

    PRESETS = {
        "clear": {},
        "sunny": {"color": {"brightness": 1.06, "contrast": 1.06, "saturation": 1.1,
                            "tint_rgb": (1.03, 1.0, 0.95)}},
        "rainy": {
            "color": {"brightness": 0.78, "contrast": 0.85, "saturation": 0.6,
                      "tint_rgb": (0.96, 0.98, 1.03)},
            "fog": {"visibility_m": 1500.0, "color_rgb": (0.60, 0.62, 0.65), "max_range_m": 600.0},
            "rain": {},
            "lens_drops": {},
        },
        "snowy": {
            "color": {"brightness": 0.95, "contrast": 0.85, "saturation": 0.7,
                      "tint_rgb": (0.97, 0.99, 1.03)},
            "fog": {"visibility_m": 1200.0, "color_rgb": (0.82, 0.84, 0.87), "max_range_m": 500.0},
            "snow": {},
        },
        "foggy": {
            "color": {"brightness": 0.95, "contrast": 0.95, "saturation": 0.8},
            "fog": {"visibility_m": 250.0, "color_rgb": (0.76, 0.77, 0.79)},
            "lens_drops": {"count": 2, "radius_min": 0.01, "radius_max": 0.025, "opacity": 0.4},
        },
    }

    def is_identity(self) -> bool:
        """True when it changes nothing (the ``clear`` preset)."""
        return (self.color.is_identity() and self.fog is None and self.rain is None and self.snow is None
                and self.lens_drops is None)

    def needs_depth(self) -> bool:
        """True when :func:`apply_weather` needs the range image (fog)."""
        return self.fog is not None


@dataclass(frozen=True)
class SensorConfig(Config):
    """Camera sensor and codec effects.

    Noise: signal-dependent Gaussian approximation of shot + read noise, per pixel and
    channel, ``sigma^2 = read_noise_dn^2 + shot_noise_gain * value`` (values in 0-255 DN).
    """

    read_noise_dn: float = option(0.0, ge=0.0, le=64.0, doc="read-noise std (DN)")
    shot_noise_gain: float = option(0.0, ge=0.0, le=16.0, doc="shot-noise variance per DN of signal")
    jpeg_quality: int | None = option(None, ge=1, le=100, doc="JPEG quality (None: no compression)")
    motion_blur: bool = option(True, doc="apply the blur vector given to apply_weather / apply_sensor")

    PRESETS = {
        "ideal": {"motion_blur": False},
        "default": {"read_noise_dn": 1.0, "shot_noise_gain": 0.06, "jpeg_quality": 92},
        "poor": {"read_noise_dn": 3.0, "shot_noise_gain": 0.3, "jpeg_quality": 50},
    }


# ----------------------------------------------------------------------------- helpers


_MASK64 = (1 << 64) - 1


def _mix_int(x: int) -> int:
    """splitmix64 finaliser on a Python int."""
    x &= _MASK64
    x = ((x ^ (x >> 30)) * 0xBF58476D1CE4E5B9) & _MASK64
    x = ((x ^ (x >> 27)) * 0x94D049BB133111EB) & _MASK64
    return x ^ (x >> 31)


def _key(*parts: int) -> int:
    """A well-mixed 64-bit key from integers (seed, stream, frame, ...)."""
    h = 0x9E3779B97F4A7C15
    for p in parts:
        h = _mix_int(h ^ _mix_int(int(p) + 0x9E3779B97F4A7C15))
    return h


def _mix(x: np.ndarray) -> np.ndarray:
    """splitmix64 finaliser, in place on a uint64 array (returns it)."""
    x ^= x >> np.uint64(30)
    x *= np.uint64(0xBF58476D1CE4E5B9)
    x ^= x >> np.uint64(27)
    x *= np.uint64(0x94D049BB133111EB)
    x ^= x >> np.uint64(31)
    return x


def _hash_u01(key: int, idx: np.ndarray) -> np.ndarray:
    """Uniform [0, 1) floats from (key, integer index array), deterministic."""
    x = idx.astype(np.uint64) + np.uint64(key)
    _mix(x)
    return (x >> np.uint64(11)).astype(np.float64) * (1.0 / (1 << 53))


@functools.lru_cache(maxsize=1)
def _gauss_table() -> np.ndarray:
    """Inverse normal CDF at the centres of 65536 equal-probability bins (float32)."""
    return ndtri((np.arange(65536) + 0.5) / 65536.0).astype(np.float32)


def _check_image(image: np.ndarray, name: str = "image") -> np.ndarray:
    image = np.asarray(image)
    if image.ndim != 3 or image.shape[2] != 3 or image.shape[0] < 1 or image.shape[1] < 1:
        raise ValueError(f"{name}: shape {image.shape} not allowed; expected (h, w, 3)")
    if image.dtype != np.uint8:
        raise ValueError(f"{name}: dtype {image.dtype} not allowed; expected uint8")
    return image


def _check_depth(depth_m: np.ndarray | None, shape: tuple[int, int]) -> np.ndarray | None:
    if depth_m is None:
        return None
    d = np.asarray(depth_m)
    if d.shape != shape:
        raise ValueError(f"depth_m: shape {d.shape} does not match the image's (h, w) = {shape}")
    if np.any(np.isnan(d)) or np.any(d < 0):
        raise ValueError("depth_m: values must be >= 0 (use inf for pixels without geometry), got NaN or < 0")
    return np.ascontiguousarray(d, dtype=np.float32)


@dataclass(frozen=True)
class _Place:
    """Where an image lies in the full frame: its pixel (i, j) centre is at full-resolution
    (x0 + (j + 0.5) * sx, y0 + (i + 0.5) * sy)."""

    x0: float
    y0: float
    sx: float
    sy: float
    w: int
    h: int
    full_w: int
    full_h: int

    def u(self) -> np.ndarray:
        return self.x0 + (np.arange(self.w, dtype=np.float64) + 0.5) * self.sx

    def v(self) -> np.ndarray:
        return self.y0 + (np.arange(self.h, dtype=np.float64) + 0.5) * self.sy


def _place(
    image: np.ndarray, x0: int, y0: int, full_w: int, full_h: int, x1: float | None, y1: float | None
) -> _Place:
    for name, val in (("x0", x0), ("y0", y0), ("full_w", full_w), ("full_h", full_h)):
        if isinstance(val, bool) or not isinstance(val, int | np.integer):
            raise ValueError(f"{name}: {val!r} must be an integer (full-resolution pixels)")
    if full_w < 1 or full_h < 1:
        raise ValueError(f"full_w, full_h: {(full_w, full_h)!r} must be >= 1")
    h, w = image.shape[:2]
    x1 = x0 + w if x1 is None else x1
    y1 = y0 + h if y1 is None else y1
    if not (x1 > x0 and y1 > y0):
        raise ValueError(f"x1, y1: {(x1, y1)!r} must exceed x0, y0 = {(x0, y0)!r}")
    return _Place(float(x0), float(y0), (x1 - x0) / w, (y1 - y0) / h, w, h, int(full_w), int(full_h))


def _check_frame_seed(frame_index: int, seed: int) -> None:
    if isinstance(frame_index, bool) or not isinstance(frame_index, int | np.integer) or frame_index < 0:
        raise ValueError(f"frame_index: {frame_index!r} must be a non-negative integer")
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"seed: {seed!r} must be a non-negative integer")


def _planar(image: np.ndarray) -> np.ndarray:
    """uint8 (h, w, 3) -> float32 planar (3, h, w): each channel contiguous, for fast in-place math."""
    out = np.empty((3,) + image.shape[:2], dtype=np.float32)
    for c, plane in enumerate(cv2.split(np.ascontiguousarray(image))):
        out[c] = plane
    return out


def _to_u8(img: np.ndarray) -> np.ndarray:
    """float32 planar (3, h, w) -> rounded, clipped uint8 (h, w, 3). Modifies ``img``."""
    planes = []
    for c in range(3):
        ch = img[c]
        ch += np.float32(0.5)
        np.clip(ch, np.float32(0.0), np.float32(255.0), out=ch)
        planes.append(ch.astype(np.uint8))
    return cv2.merge(planes)


# ----------------------------------------------------------------------------- colour and fog


def _color_matrix(cfg: ColorConfig) -> tuple[np.ndarray, float]:
    """The colour change as one affine map ``out = M @ rgb + offset`` (DN)."""
    g = np.diag(np.asarray(cfg.tint_rgb, dtype=np.float64) * cfg.brightness)
    luma = np.array([[0.299, 0.587, 0.114]])
    sat = cfg.saturation * np.eye(3) + (1.0 - cfg.saturation) * np.ones((3, 1)) @ luma
    return cfg.contrast * sat @ g, 127.5 * (1.0 - cfg.contrast)


def _color(img: np.ndarray, cfg: ColorConfig) -> None:
    """In place on float32 planar (3, h, w) in DN: tint * brightness, saturation about the luma,
    contrast about mid-grey."""
    if cfg.is_identity():
        return
    f32 = np.float32
    m, off = _color_matrix(cfg)
    sh = img.shape[1:]
    tmp = _scratch("tmp", sh)
    new01 = [_scratch("c0", sh), _scratch("c1", sh)]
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
    img = _planar(_check_image(image))
    _color(img, config)
    return _to_u8(img)


def _fog(img: np.ndarray, depth: np.ndarray, cfg: FogConfig) -> None:
    """In place on float32 planar (3, h, w)."""
    f32 = np.float32
    t = _scratch("fog", depth.shape)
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
    image = _check_image(image)
    depth = _check_depth(depth_m, image.shape[:2])
    if depth is None:
        raise ValueError("depth_m: fog needs the range image (h, w) in metres, got None")
    img = _planar(image)
    _fog(img, depth, config)
    return _to_u8(img)


# ----------------------------------------------------------------------------- particles


@functools.lru_cache(maxsize=8)  # the full frame and every ROI of a frame share one state
def _particle_state(cfg: ParticleConfig, key: int, frame: int, aspect: float) -> dict[str, np.ndarray]:
    """Positions (frame-height units) and looks of every particle of the volume at ``frame``.

    Depends only on (cfg, key, frame, aspect), never on the region being drawn.
    """
    n = cfg.count
    idx = np.arange(n, dtype=np.uint64)
    u = [_hash_u01(_key(key, k), idx) for k in range(6)]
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
    x = lo + (hi - lo) * _hash_u01(_key(key, 99), cyc_key) + (y + m) * tanw
    if cfg.wobble > 0.0:
        x = x + cfg.wobble * p * np.sin(2.0 * math.pi * (frame * (0.01 + 0.02 * u[3]) + u[4]))
    alpha = cfg.opacity * (0.35 + 0.65 * p) * (0.7 + 0.3 * u[5])
    out = {"x": x, "y": y, "dx": -streak * tanw, "dy": -streak, "r": radius, "alpha": alpha, "depth": depth}
    for a in out.values():
        a.setflags(write=False)  # cached: shared between calls
    return out


def _draw_particles(
    img: np.ndarray, depth: np.ndarray | None, pl: _Place, cfg: ParticleConfig, key: int, frame: int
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
    image = _check_image(image)
    _check_frame_seed(frame_index, seed)
    pl = _place(image, x0, y0, full_w, full_h, x1, y1)
    depth = _check_depth(depth_m, image.shape[:2])
    img = _planar(image)
    stream = _STREAM_SNOW if isinstance(config, SnowConfig) else _STREAM_RAIN
    _draw_particles(img, depth, pl, config, _key(seed, stream), int(frame_index))
    return _to_u8(img)


# ----------------------------------------------------------------------------- lens drops


@functools.lru_cache(maxsize=8)
def _drops_state(cfg: LensDropsConfig, key: int, frame: int, aspect: float) -> dict[str, np.ndarray]:
    """Centre (frame-height units), radius and envelope of each slot's current drop."""
    n = cfg.count
    slot = np.arange(n, dtype=np.uint64)
    life = cfg.lifetime_frames * (0.6 + 0.8 * _hash_u01(_key(key, 1), slot))
    phase = _hash_u01(_key(key, 2), slot)
    tt = frame / life + phase
    cycle = np.floor(tt)
    age = tt - cycle  # 0 -> 1 over the drop's life
    ck = (slot << np.uint64(32)) | cycle.astype(np.uint64)
    x = _hash_u01(_key(key, 3), ck) * aspect
    y = _hash_u01(_key(key, 4), ck) * (1.0 + cfg.slide) - cfg.slide + cfg.slide * age
    r = cfg.radius_min + (cfg.radius_max - cfg.radius_min) * _hash_u01(_key(key, 5), ck) ** 2
    env = np.clip(np.minimum(age / 0.05, (1.0 - age) / 0.15), 0.0, 1.0)
    out = {"x": x, "y": y, "r": r, "env": env}
    for a in out.values():
        a.setflags(write=False)  # cached: shared between calls
    return out


def _draw_drops(img: np.ndarray, pl: _Place, cfg: LensDropsConfig, key: int, frame: int) -> None:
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
    image = _check_image(image)
    _check_frame_seed(frame_index, seed)
    pl = _place(image, x0, y0, full_w, full_h, x1, y1)
    img = _planar(image)
    _draw_drops(img, pl, config, _key(seed, _STREAM_DROPS), int(frame_index))
    return _to_u8(img)


# ----------------------------------------------------------------------------- sensor effects


def _noise(img: np.ndarray, pl: _Place, read: float, shot: float, key: int) -> None:
    """Signal-dependent Gaussian noise from a hash of (seed, frame, full-res pixel, channel).

    In place on float32 planar (3, h, w). One 64-bit hash per pixel gives three 16-bit
    fields, mapped to N(0, 1) through an inverse-CDF table.
    """
    if read == 0.0 and shot == 0.0:
        return
    u = np.floor(pl.u()).astype(np.uint64)
    v = np.floor(pl.v()).astype(np.uint64)
    h = _scratch("hash", (pl.h, pl.w), np.uint64)
    np.bitwise_or((v << np.uint64(32))[:, None], u[None, :], out=h)
    h += np.uint64(key)
    tmp = _scratch("hash_tmp", (pl.h, pl.w), np.uint64)
    for shift, mult in ((30, 0xBF58476D1CE4E5B9), (27, 0x94D049BB133111EB), (31, None)):  # splitmix64
        h ^= np.right_shift(h, np.uint64(shift), out=tmp)
        if mult is not None:
            h *= np.uint64(mult)
    table = _gauss_table()
    f32 = np.float32
    # A lower-resolution image averages sx * sy sensor pixels: less noise per pixel.
    scale = f32(1.0 / math.sqrt(max(1.0, pl.sx * pl.sy)))
    idx = _scratch("idx", h.shape, np.intp)
    z = _scratch("z", h.shape)
    sigma = _scratch("sigma", h.shape)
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
    image = _check_image(image)
    _check_frame_seed(frame_index, seed)
    for name, val in (("read_noise_dn", read_noise_dn), ("shot_noise_gain", shot_noise_gain)):
        if not (isinstance(val, int | float) and math.isfinite(val) and val >= 0):
            raise ValueError(f"{name}: {val!r} must be a finite number >= 0")
    pl = _place(image, x0, y0, full_w, full_h, x1, y1)
    img = _planar(image)
    _noise(img, pl, float(read_noise_dn), float(shot_noise_gain), _key(seed, _STREAM_NOISE, frame_index))
    return _to_u8(img)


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


def _blur(img: np.ndarray, blur_px: tuple[float, float]) -> None:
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
    img = _check_image(image)
    k = motion_blur_kernel(blur_px)
    return cv2.filter2D(img, -1, k, borderType=cv2.BORDER_REFLECT_101)


def apply_jpeg(image: np.ndarray, quality: int, x0: int = 0, y0: int = 0) -> np.ndarray:
    """Encode to JPEG at ``quality`` (1-100) and decode (OpenCV / libjpeg, 4:2:0 chroma).

    The 16-pixel block grid is aligned with the full frame's: give the image's offset in the
    full frame (an ROI) and it is padded on the top/left so its blocks fall where the full
    frame's do. Approximate for ROIs (see :func:`roi_margin`).
    """
    img = _check_image(image)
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


def _sensor(img: np.ndarray, pl: _Place, sensor: SensorConfig, key_noise: int) -> np.ndarray:
    _noise(img, pl, sensor.read_noise_dn, sensor.shot_noise_gain, key_noise)
    out = _to_u8(img)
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
    image = _check_image(image)
    _check_frame_seed(frame_index, seed)
    pl = _place(image, x0, y0, full_w, full_h, x1, y1)
    img = _planar(image)
    if config.motion_blur:
        if len(blur_px) != 2:
            raise ValueError(f"blur_px: {blur_px!r} must be (dx, dy) in full-resolution pixels")
        _blur(img, (float(blur_px[0]) / pl.sx, float(blur_px[1]) / pl.sy))
    return _sensor(img, pl, config, _key(seed, _STREAM_NOISE, frame_index))


# ----------------------------------------------------------------------------- everything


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
    uint8 image. Exact for ROIs without blur/JPEG; see the module docstring.
    """
    if not isinstance(config, WeatherConfig):
        raise ValueError(f"config: expected a WeatherConfig, got {type(config).__name__}")
    if sensor is not None and not isinstance(sensor, SensorConfig):
        raise ValueError(f"sensor: expected a SensorConfig or None, got {type(sensor).__name__}")
    image = _check_image(image)
    _check_frame_seed(frame_index, seed)
    pl = _place(image, x0, y0, full_w, full_h, x1, y1)
    depth = _check_depth(depth_m, image.shape[:2])
    if config.fog is not None and depth is None:
        raise ValueError("depth_m: this weather has fog, which needs the range image (h, w) in metres")
    if sensor is None and config.is_identity():
        return image.copy()
    frame = int(frame_index)
    img = _planar(image)
    _color(img, config.color)
    if config.fog is not None:
        _fog(img, depth, config.fog)  # type: ignore[arg-type]
    if sensor is not None and sensor.motion_blur:
        if len(blur_px) != 2:
            raise ValueError(f"blur_px: {blur_px!r} must be (dx, dy) in full-resolution pixels")
        _blur(img, (float(blur_px[0]) / pl.sx, float(blur_px[1]) / pl.sy))
    if config.rain is not None:
        _draw_particles(img, depth, pl, config.rain, _key(seed, _STREAM_RAIN), frame)
    if config.snow is not None:
        _draw_particles(img, depth, pl, config.snow, _key(seed, _STREAM_SNOW), frame)
    if config.lens_drops is not None:
        _draw_drops(img, pl, config.lens_drops, _key(seed, _STREAM_DROPS), frame)
    if sensor is None:
        return _to_u8(img)
    return _sensor(img, pl, sensor, _key(seed, _STREAM_NOISE, frame))
