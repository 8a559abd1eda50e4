"""What the observer believes about the target: the observation's target part.

An *estimator* turns one step's situation into an :class:`Estimate`. The oracle copies the
truth; the sensor-based estimators (``classical``, later ``learned``) run detector model ->
perception pipeline -> tracker on simulated sensor readings and never look at the truth
except through those sensors. All of them fill the same :class:`Estimate`, hence the same
observation layout.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from cuav_env.sensors.camera import Box, Camera, CameraPose, ImageEffects
from cuav_env.truth import Truth

Vec3 = tuple[float, float, float]
ZERO3: Vec3 = (0.0, 0.0, 0.0)
UNKNOWN3: Vec3 = (math.inf, math.inf, math.inf)  # the 1-sigma of a target without a track
TARGET_ID = 1
"""truth_id of the env's target in detections and radar returns (scoring only)."""
OTHER_TARGET_ID0 = 2
"""truth_id of ``EnvConfig.other_targets[0]`` (the next ones count up; scoring only: the pipeline never reads it)."""


def other_target_id(k: int) -> int:
    """truth_id of ``EnvConfig.other_targets[k]``."""
    return OTHER_TARGET_ID0 + k


@dataclass(frozen=True, slots=True)
class Estimate:
    """The observer's belief about one target at one instant.

    Relative quantities are in the observer's heading frame (forward, left, up); world
    quantities in the ENU world frame; ``covariance`` is the 6x6 world (position, velocity)
    covariance, the observer's own-position error included (:attr:`TargetEstimate.world_covariance`), while
    ``pos_std_heading`` is the σ of the position relative to the observer's own estimate, which that error does
    not touch (the track filter's); camera-frame range/angles describe the latest camera measurement.
    """

    t: float
    has_track: bool
    in_view: bool  # the target was detected in the current frame
    rel_pos_heading: Vec3 = ZERO3
    rel_vel_heading: Vec3 = ZERO3
    pos_std_heading: Vec3 = ZERO3  # (inf, inf, inf) without a track: nothing is known
    vel_std_heading: Vec3 = ZERO3
    box: Box | None = None  # detection box in full-resolution pixels (current frame)
    payload_prob: float = 0.5
    position_world: Vec3 | None = None
    velocity_world: Vec3 | None = None
    covariance: np.ndarray | None = None
    distance: float | None = None
    azimuth: float | None = None  # rad, camera frame
    elevation: float | None = None
    source: str = "none"  # oracle | camera | radar | ground_camera | fused (more than one of them) | none
    # the observer's own velocity (heading frame) and attitude as its navigation estimates them (sensor
    # modes); None: the observation takes the truth (oracle)
    own_vel_heading: Vec3 | None = None
    own_roll: float | None = None
    own_pitch: float | None = None
    # scoring only: the truth id (TARGET_ID, OTHER_TARGET_ID0 + k, -1 clutter) most of the belief's track's
    # recent measurements came from (Track.recent_truth_id); None without a track
    truth_id: int | None = None

    def as_info(self) -> dict[str, Any]:
        """Plain-data form for ``info["estimate"]`` (degrees for angles)."""
        return {
            "t": self.t,
            "has_track": self.has_track,
            "in_view": self.in_view,
            "source": self.source,
            "position": list(self.position_world) if self.position_world is not None else None,
            "velocity": list(self.velocity_world) if self.velocity_world is not None else None,
            "covariance": self.covariance.tolist() if self.covariance is not None else None,
            "distance": self.distance,
            "azimuth_deg": math.degrees(self.azimuth) if self.azimuth is not None else None,
            "elevation_deg": math.degrees(self.elevation) if self.elevation is not None else None,
            "box": list(self.box) if self.box is not None else None,
            "payload_prob": self.payload_prob,
            "truth_id": self.truth_id,
        }


class Estimator(Protocol):
    """Interface every perception mode implements."""

    def reset(self, rng: np.random.Generator, truth: Truth) -> None:
        """Start an episode (draw per-episode biases etc. from ``rng``)."""

    def update(self, truth: Truth, camera: Camera, cam_pose: CameraPose,
               effects: ImageEffects | None = None, ground: Any = None, others: Sequence[Truth] = ()) -> Estimate:
        """One control step. ``truth`` feeds the *simulated sensors* only; ``effects`` are the
        frame's weather/sensor effects for any pixels the estimator renders; ``ground`` is a ground
        camera's frame taken at this step (:class:`cuav_env.sensors.ground_camera.GroundFrame`) or None;
        ``others`` are the other intruders' truths (``EnvConfig.other_targets``), which the sensors see too."""

    def known_drones(self, t: float) -> tuple[np.ndarray | None, list[np.ndarray]]:
        """Where the observer believes it is at ``t`` (None: it does not know yet) and where it believes the other
        drones it knows of are (every one but its target), for the autopilot's keep-clear."""


class OracleEstimator:
    """``perception="oracle"``: the truth, with zero uncertainty (for fast RL and baselines)."""

    def __init__(self, loaded: bool):
        self.payload_prob = 1.0 if loaded else 0.0
        self._latest: tuple[Truth, Sequence[Truth]] | None = None

    def reset(self, rng: np.random.Generator, truth: Truth) -> None:
        self._latest = None

    def known_drones(self, t: float) -> tuple[np.ndarray | None, list[np.ndarray]]:
        """The truth of the latest update: the observer's position and the other intruders'."""
        if self._latest is None:
            return None, []
        truth, others = self._latest
        return (np.asarray(truth.observer.position, dtype=float),
                [np.asarray(o.target.position, dtype=float) for o in others])

    def update(self, truth: Truth, camera: Camera, cam_pose: CameraPose,
               effects: ImageEffects | None = None, ground: Any = None, others: Sequence[Truth] = ()) -> Estimate:
        self._latest = (truth, others)  # kept as they are: known_drones reads them only with keep_clear_m
        return Estimate(
            t=truth.t, has_track=True, in_view=truth.in_view, rel_pos_heading=truth.rel_pos_heading,
            rel_vel_heading=truth.rel_vel_heading, box=truth.box, payload_prob=self.payload_prob,
            position_world=truth.target.position, velocity_world=truth.target.velocity,
            distance=truth.distance, azimuth=truth.azimuth, elevation=truth.elevation, source="oracle",
            truth_id=TARGET_ID)


def world_to_heading(vec: Vec3, yaw: float) -> Vec3:
    """A world-frame vector in the heading frame of an observer with heading ``yaw``."""
    c, s = math.cos(yaw), math.sin(yaw)
    return (c * vec[0] + s * vec[1], -s * vec[0] + c * vec[1], vec[2])


def heading_std(cov3: np.ndarray, yaw: float) -> Vec3:
    """1-sigma of a world 3x3 covariance along the heading-frame axes."""
    c, s = math.cos(yaw), math.sin(yaw)
    rot = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
    d = np.diag(rot @ cov3 @ rot.T)
    return (math.sqrt(max(d[0], 0.0)), math.sqrt(max(d[1], 0.0)), math.sqrt(max(d[2], 0.0)))
