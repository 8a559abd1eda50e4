"""Configs of the image-space weather (colour, fog, rain, snow, lens drops) and of the camera sensor."""

from __future__ import annotations

from dataclasses import dataclass

from perception.validation import Config, ConfigError, option

RGB = tuple[float, float, float]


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
