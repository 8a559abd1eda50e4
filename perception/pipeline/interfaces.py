"""The pluggable parts of the pipeline: a :class:`DistanceEstimator` (range from a detection, and
optionally the pixel to measure the angles at: :class:`AimingDistanceEstimator`) and a
:class:`PayloadClassifier` (P(loaded) from a crop)."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from perception.camera_model import Intrinsics
from perception.types import Detection, ImagePatch


@runtime_checkable
class DistanceEstimator(Protocol):
    """Range to a detected target: ``estimate(det, crop or None, intrinsics) -> (range_m, sigma_m)``; the crop
    is the detection's :class:`~perception.types.ImagePatch` (a method that needs none may ignore it)."""

    def estimate(self, det: Detection, crop: ImagePatch | None, intr: Intrinsics) -> tuple[float, float]: ...


@runtime_checkable
class AimingDistanceEstimator(DistanceEstimator, Protocol):
    """A :class:`DistanceEstimator` that also says where the target's centre of mass images:
    ``estimate_aimed(det, crop or None, intrinsics) -> (range_m, sigma_m, (u, v))``; the pipeline
    then measures azimuth and elevation at (u, v) instead of at the box centre."""

    def estimate_aimed(self, det: Detection, crop: ImagePatch | None, intr: Intrinsics
                       ) -> tuple[float, float, tuple[float, float]]: ...


@runtime_checkable
class PayloadClassifier(Protocol):
    """Loaded/unloaded classifier on a detection's :class:`~perception.types.ImagePatch`:
    ``prob_loaded(crop) -> P(loaded)`` in [0, 1]."""

    def prob_loaded(self, crop: ImagePatch) -> float: ...
