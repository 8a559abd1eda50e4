"""Camera settings: the observer's onboard camera (:class:`CameraConfig`, presets ``sim``, ``flight``, ``hd720``)
and the ground pan-tilt camera beside the radar (:class:`GroundCameraConfig`). :mod:`cuav_env.config` holds them
in :class:`~cuav_env.config.EnvConfig`."""

from __future__ import annotations

import math
from dataclasses import dataclass

from perception.validation import Config, ConfigError, option


@dataclass(frozen=True)
class CameraConfig(Config):
    """The observer's camera. ``tilt_deg`` is the gimbal pitch: negative looks down."""

    PRESETS = {
        "sim": {"width": 1920, "height": 1080, "hfov_deg": 82.0, "fps": 30.0},
        "flight": {"width": 1920, "height": 1080, "hfov_deg": 62.7, "fps": 30.0},
        "hd720": {"width": 1280, "height": 720, "hfov_deg": 82.0, "fps": 30.0},
    }

    width: int = option(1920, ge=16, le=8192, doc="full-resolution width (px)")
    height: int = option(1080, ge=16, le=8192, doc="full-resolution height (px)")
    hfov_deg: float = option(82.0, gt=1.0, lt=170.0, doc="horizontal field of view")
    fps: float = option(30.0, gt=0.0, le=240.0, doc="frame rate")
    tilt_deg: float = option(-5.0, ge=-90.0, le=90.0, doc="gimbal pitch; negative looks down")
    mount: str = option("gimbal", choices=("gimbal", "fixed"),
                        doc="gimbal: stabilised in roll and pitch; fixed: follows the body")
    offset: tuple[float, float, float] = option((0.08, 0.0, -0.1), ge=-1.0, le=1.0,
                                                doc="camera position in the body frame (m)")
    near: float = option(0.5, gt=0.0, le=10.0, doc="near clip plane (m); beyond the observer's own propellers")
    far: float = option(2000.0, gt=1.0, le=20000.0, doc="far clip plane (m)")
    exposure_s: float = option(0.004, gt=0.0, le=0.1, doc="exposure time: motion blur = image motion x exposure")
    supersample: int = option(3, ge=1, le=4, doc="anti-aliasing of native-resolution renders: sub-samples per axis")


@dataclass(frozen=True)
class GroundCameraConfig(Config):
    """A fixed pan-tilt camera; pan is the azimuth of the optical axis from east towards north, tilt its
    elevation above the horizontal (degrees)."""

    # on a mast 3 m north of the default radar (RadarConfig.mounting_location)
    position: tuple[float, float, float] = option((-150.0, 3.0, 4.0), ge=-1e5, le=1e5, length=3,
                                                  doc="camera position, world ENU (m); the height is above the "
                                                      "ground and obstacles under it")
    width: int = option(1920, ge=16, le=8192, doc="image width (px)")
    height: int = option(1080, ge=16, le=8192, doc="image height (px)")
    hfov_deg: float = option(10.0, gt=0.5, lt=120.0, doc="horizontal field of view: 10 deg covers four radar "
                                                           "elevation sigmas of a fresh cue")
    fps: float = option(10.0, gt=0.0, le=120.0, doc="frames given to the detector per second (at most one per "
                                                     "control step: fps <= the env's control_hz)")
    pan_rate_deg_s: float = option(90.0, gt=0.0, doc="fastest pan (deg/s)")
    tilt_rate_deg_s: float = option(60.0, gt=0.0, doc="fastest tilt (deg/s)")
    tilt_limits_deg: tuple[float, float] = option((-20.0, 85.0), ge=-90.0, le=90.0, length=2,
                                                  doc="[lowest, highest] tilt (deg)")
    home_pan_deg: float = option(0.0, ge=-180.0, le=360.0, doc="pan before there is any cue (deg)")
    home_tilt_deg: float = option(5.0, ge=-90.0, le=90.0, doc="tilt before there is any cue (deg)")
    pointing_bias_std_deg: float = option(0.05, ge=0.0, doc="σ of each encoder's per-episode bias (deg)")
    pointing_noise_std_deg: float = option(0.01, ge=0.0, doc="σ of each encoder reading's white noise (deg)")
    far: float = option(3000.0, gt=1.0, le=20000.0, doc="far clip plane (m)")

    PRESETS = {
        "default": {},
        "wide": {"hfov_deg": 20.0},
        "perfect": {"pointing_bias_std_deg": 0.0, "pointing_noise_std_deg": 0.0},
    }

    def validate(self) -> None:
        lo, hi = self.tilt_limits_deg
        if not lo < hi:
            raise ConfigError("tilt_limits_deg", f"{list(self.tilt_limits_deg)!r} is not allowed; expected "
                                                 "lowest < highest")
        if not lo <= self.home_tilt_deg <= hi:
            raise ConfigError("home_tilt_deg", f"{self.home_tilt_deg!r} is not allowed; expected inside "
                                               f"tilt_limits_deg {list(self.tilt_limits_deg)}")

    @property
    def pointing_std_deg(self) -> float:
        """σ of one encoder reading, bias and noise together (what the pipeline should assume)."""
        return math.hypot(self.pointing_bias_std_deg, self.pointing_noise_std_deg)
