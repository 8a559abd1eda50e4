"""Per-episode viewing conditions: weather, sky, sun and lighting, effect seeds.

Drawn once per episode from the env's generator, so ``reset(seed=s)`` reproduces them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cuav_env.sensors.camera import ImageEffects, Lighting
from cuav_env.sensors.sky import SkyConfig
from cuav_env.sensors.weather import SensorConfig, WeatherConfig

SKY_FOR_WEATHER = {"clear": "cloudy", "sunny": "clear", "rainy": "overcast", "snowy": "overcast",
                   "foggy": "overcast"}
"""Which sky goes with which weather (clouds for a fair day, overcast when it rains or snows)."""


@dataclass(frozen=True)
class Conditions:
    """What the camera sees the world under during one episode."""

    weather_name: str
    weather: WeatherConfig
    sky: SkyConfig
    lighting: Lighting
    sensor: SensorConfig
    seed: int  # seeds the weather particles, lens drops and sensor noise

    def effects(self, frame_index: int, blur_px: tuple[float, float] = (0.0, 0.0)) -> ImageEffects:
        """The image effects of frame ``frame_index`` (same for the full frame and its ROIs);
        ``blur_px`` is the image motion during the exposure (full-resolution pixels)."""
        return ImageEffects(self.weather, self.sensor, self.seed, frame_index, blur_px)


def draw_conditions(weathers: tuple[str, ...], sensor: str, rng: np.random.Generator, shadows: bool = False
                    ) -> Conditions:
    """Pick the weather (uniformly from ``weathers``), a sun position and the matching light."""
    name = weathers[int(rng.integers(len(weathers)))] if len(weathers) > 1 else weathers[0]
    sun_az = float(rng.uniform(-180.0, 180.0))
    sun_el = float(rng.uniform(25.0, 70.0))
    seed = int(rng.integers(2**31 - 1))
    sky = SkyConfig.preset(SKY_FOR_WEATHER[name]).replace(sun_azimuth_deg=sun_az, sun_elevation_deg=sun_el,
                                                          seed=int(rng.integers(2**16)))
    overcast = SKY_FOR_WEATHER[name] == "overcast"
    az, el = math.radians(sun_az), math.radians(sun_el)
    light_dir = (math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el))
    lighting = Lighting(direction=light_dir, color=(1.0, 0.98, 0.94), ambient=0.75 if overcast else 0.55,
                        diffuse=0.25 if overcast else 0.5, specular=0.03, shadows=shadows)
    return Conditions(name, WeatherConfig.preset(name), sky, lighting, SensorConfig.preset(sensor), seed)
