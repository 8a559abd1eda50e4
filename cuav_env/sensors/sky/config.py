"""The procedural sky's parameters (:class:`SkyConfig`, presets) and the sun's direction."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from perception.validation import Config, option

RGB = tuple[float, float, float]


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
