"""What a :class:`~cuav_env.sensing.SensorEstimator` step gave its pipeline, as plain records: the onboard
camera's frame, a ground camera's frame, and all of one step's inputs in order (:class:`SensorInputs`,
which can feed the same inputs to other pipelines, as the tracking evaluation's camera-only and
radar-only shadows do)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from perception.camera_model import Intrinsics
from perception.geometry import Mount
from perception.pipeline import GroundCameraReading, NavSample, Perception, PerceptionResult
from perception.tracking import PositionMeasurement
from perception.types import Detection, ImagePatch


@dataclass(frozen=True, eq=False)
class CameraFrame:
    """One camera frame as the pipeline gets it: stamp, detections, interpolated navigation, intrinsics, mount."""

    t: float
    detections: list[Detection]
    nav: NavSample | None
    intrinsics: Intrinsics
    mount: Mount
    crops: list[ImagePatch] | None = None  # one full-resolution patch per detection (learned mode)


@dataclass(frozen=True, eq=False)
class GroundCameraInput:
    """One ground-camera frame as the pipeline got it: stamp, detections, encoder reading, intrinsics, crops."""

    t: float
    detections: list[Detection]
    reading: GroundCameraReading
    intrinsics: Intrinsics
    crops: list[ImagePatch] | None = None


@dataclass(frozen=True, eq=False)
class SensorInputs:
    """Everything one :meth:`SensorEstimator.update` gave its pipeline, in order (to feed other pipelines)."""

    t: float
    velocity: tuple[float, np.ndarray, float] | None
    fix: tuple[float, np.ndarray] | None
    frame: CameraFrame | None
    radar: tuple[float, list[PositionMeasurement]] | None
    radar_coverage: Callable[[np.ndarray], bool] | None
    result: PerceptionResult | None  # the estimator's own pipeline's result for ``frame``
    ground: GroundCameraInput | None = None

    def feed(self, perception: Perception) -> PerceptionResult | None:
        """Give ``perception`` the same inputs in the same order; its result for the frame (None: no frame)."""
        if self.velocity is not None:
            perception.add_velocity(*self.velocity)
        if self.fix is not None:
            perception.add_fix(*self.fix)
        res = None
        if self.frame is not None:
            f = self.frame
            res = perception.update(f.t, f.detections, f.nav, f.intrinsics, f.mount, crops=f.crops)
        if self.radar is not None:
            perception.update_radar(self.radar[0], self.radar[1], self.radar_coverage)
        if self.ground is not None:
            g = self.ground
            perception.update_ground_camera(g.t, g.detections, g.reading, g.intrinsics, crops=g.crops)
        return res
