"""Scenario presets: where the observer and the target start and how the target flies.

These are single-observer situations; ``EnvConfig.other_targets`` adds intruders beside the target
(drawn from the same preset, :mod:`cuav_env.envs.intruders`). ``radar_cue`` is SPEC §1's opening: the
target starts beyond the camera's reach, inside the default ground radar's beam, so the radar's cue is all the observer
has until it is close enough to see it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from cuav_env.scenarios.behaviours import MIN_ALTITUDE
from perception.validation import ConfigError

BEARING_FROM = ("heading", "east")
"""What a preset's ``bearing_deg`` is measured from: the observer's heading, or east (the world frame)."""


@dataclass(frozen=True)
class ScenarioPreset:
    """Start geometry ranges (m, deg) and the target behaviour."""

    name: str
    behaviour: str
    range_m: tuple[float, float]  # initial observer-target distance (horizontal)
    bearing_deg: tuple[float, float]  # target bearing from the observer's heading (or from east, below)
    target_altitude: tuple[float, float]  # m above ground
    observer_yaw_deg: tuple[float, float] = (-180.0, 180.0)
    description: str = ""
    bearing_from: str = "heading"  # "heading": bearing_deg is from the observer's heading; "east": world frame

    def __post_init__(self) -> None:
        if self.bearing_from not in BEARING_FROM:
            raise ConfigError("bearing_from", f"{self.bearing_from!r} is not allowed; choose from {list(BEARING_FROM)}")


SCENARIOS: dict[str, ScenarioPreset] = {
    "chase": ScenarioPreset("chase", "waypoints", (20.0, 40.0), (-20.0, 20.0), (20.0, 45.0),
                            description="target flies random waypoints; observer starts behind it"),
    "hover": ScenarioPreset("hover", "hover", (15.0, 60.0), (-30.0, 30.0), (10.0, 50.0),
                            description="target hovers in place"),
    "evasive": ScenarioPreset("evasive", "evasive", (25.0, 40.0), (-20.0, 20.0), (20.0, 45.0),
                              description="target breaks away when the observer comes within 30 m"),
    "approach_retreat": ScenarioPreset("approach_retreat", "approach_retreat", (20.0, 20.0), (0.0, 0.0),
                                       (30.0, 30.0), observer_yaw_deg=(0.0, 0.0),
                                       description="published flight-test pattern: hovers at 20..100 m"),
    "up_down": ScenarioPreset("up_down", "up_down", (35.0, 35.0), (0.0, 0.0), (30.0, 30.0),
                              observer_yaw_deg=(0.0, 0.0),
                              description="flight-test pattern: hovers 10 m above and below its start"),
    "left_right": ScenarioPreset("left_right", "left_right", (35.0, 35.0), (0.0, 0.0), (30.0, 30.0),
                                 observer_yaw_deg=(0.0, 0.0),
                                 description="flight-test pattern: hovers 10 m left and right of its start"),
    "turn_in_place": ScenarioPreset("turn_in_place", "turn_in_place", (35.0, 35.0), (0.0, 0.0), (30.0, 30.0),
                                    observer_yaw_deg=(0.0, 0.0),
                                    description="flight-test pattern: one slow turn on the spot"),
    "radar_cue": ScenarioPreset("radar_cue", "waypoints", (150.0, 250.0), (-45.0, 45.0), (20.0, 45.0),
                                bearing_from="east",
                                description="target starts 150-250 m away (east of the start, in the default "
                                            "radar's beam), beyond the camera's reach; the observer faces "
                                            "anywhere and has only the radar's cue until it sees it"),
}


def sample_start(preset: ScenarioPreset, rng: np.random.Generator, observer_altitude: float
                 ) -> tuple[np.ndarray, float, np.ndarray, float]:
    """Observer position and yaw, target position and yaw for one episode."""
    yaw = math.radians(rng.uniform(*preset.observer_yaw_deg))
    observer = np.array([0.0, 0.0, observer_altitude])
    target, target_yaw = sample_target_start(preset, rng, observer, yaw)
    return observer, yaw, target, target_yaw


def sample_target_start(preset: ScenarioPreset, rng: np.random.Generator, observer: np.ndarray,
                        observer_yaw: float) -> tuple[np.ndarray, float]:
    """A target's start position (height above ground) and yaw for an observer at ``observer`` facing
    ``observer_yaw`` (rad)."""
    dist = rng.uniform(*preset.range_m)
    drawn = math.radians(rng.uniform(*preset.bearing_deg))
    bearing = drawn if preset.bearing_from == "east" else observer_yaw + drawn
    alt = rng.uniform(*preset.target_altitude)
    target = np.array([observer[0] + dist * math.cos(bearing), observer[1] + dist * math.sin(bearing), alt])
    return target, bearing + rng.uniform(-0.5, 0.5)


PATH_OBSERVER_BEHIND_M = 30.0
"""How far behind a drawn path's first point the observer starts (m, horizontally)."""


def path_start(points: np.ndarray, clearance: Callable[[float, float], float]
               ) -> tuple[np.ndarray, float, np.ndarray, float]:
    """Observer and target starts for a target that flies a drawn path (world heights, not lifted):
    the target at the path's first point heading along it; the observer ``PATH_OBSERVER_BEHIND_M``
    behind that point on the same line, at the target's height or ``MIN_ALTITUDE`` above whatever is
    under it, facing it (``reset(options={"observer_start": ...})`` puts it elsewhere)."""
    pts = np.asarray(points, dtype=float)
    target = pts[0].copy()
    ahead = [p for p in pts[1:] if math.hypot(*(p[:2] - target[:2])) > 1e-6]
    target_yaw = math.atan2(ahead[0][1] - target[1], ahead[0][0] - target[0]) if ahead else 0.0
    ox = float(target[0]) - PATH_OBSERVER_BEHIND_M * math.cos(target_yaw)
    oy = float(target[1]) - PATH_OBSERVER_BEHIND_M * math.sin(target_yaw)
    observer = np.array([ox, oy, max(float(target[2]), clearance(ox, oy) + MIN_ALTITUDE)])
    return observer, target_yaw, target, target_yaw
