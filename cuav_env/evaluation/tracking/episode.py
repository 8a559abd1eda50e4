"""The evaluation's scenarios (patterns, durations, start geometry, the ground radar) and
:class:`EpisodeRecord`, the per-step truth and estimates of one episode."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

HOVER_PATTERNS = ("approach_retreat", "up_down", "left_right", "turn_in_place")
PATTERNS = (*HOVER_PATTERNS, "chase")
DURATION_S = {"approach_retreat": 100.0, "up_down": 42.0, "left_right": 42.0, "turn_in_place": 18.0, "chase": 60.0}
START_RANGE_M = {"approach_retreat": 20.0, "up_down": 35.0, "left_right": 35.0, "turn_in_place": 35.0}
EVAL_RADAR: dict[str, Any] = {"mounting_location": [-150.0, 0.0, 2.0], "boresight_azimuth_deg": 0.0,
                              "boresight_elevation_deg": 10.0}
VARIANTS = ("fused", "camera_only", "radar_only")
OBSERVER_START = (0.0, 0.0, 30.0, 0.0)
TARGET_ALTITUDE = 30.0
HOLD_SPEED = 0.3  # m/s: the target counts as hovering at a stop below this speed
HOLD_TOLERANCE = 1.5  # m from the stop


@dataclass
class EpisodeRecord:
    """Per-step truth and estimates of one episode, and the raw measurements of the target."""

    pattern: str
    seed: int
    navigation: str
    t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    target: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    observer: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    target_speed: np.ndarray = field(default_factory=lambda: np.zeros(0))
    est: dict[str, np.ndarray] = field(default_factory=dict)  # variant -> (T, 3) world position (nan: no track)
    est_rel: dict[str, np.ndarray] = field(default_factory=dict)  # variant -> (T, 3) relative to own estimate
    nees: dict[str, np.ndarray] = field(default_factory=dict)  # variant -> (T,) world NEES (nan: no track)
    in_view: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))  # fused track saw a detection
    raw_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    raw: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # world position of each raw measurement
    raw_rel: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    raw_target: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    raw_observer: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    radar: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    radar_target: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    yaw_bias_deg: float = 0.0
    steps: int = 0
    wall_s: float = 0.0
    crashed: str | None = None

    @property
    def true_rel(self) -> np.ndarray:
        """True target − observer (T, 3)."""
        return self.target - self.observer
