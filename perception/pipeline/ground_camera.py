"""Detections of a fixed pan-tilt camera -> world position measurements (source ``ground_camera``).

A ground camera (beside the radar, SPEC: "optionally a ground PTZ camera") stands on a surveyed
point and reports its pan and tilt from encoders: its pose needs no navigation filter. A long lens
makes its angles very precise (a pixel is a few thousandths of a degree; the encoders' σ dominates),
while its range is as poor as any monocular range of a target of unknown size. Its measurement is
therefore the same long thin ellipsoid as the observer camera's, pointed far more precisely, and the
radar (or later the observer camera) supplies the range. The encoders' σ and the survey σ are folded
into R with the same Jacobians as the observer's attitude and GNSS errors
(:func:`perception.tracking.camera_measurement`).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import numpy as np

from perception.angles import approx_pixel_to_angles, pixel_to_angles
from perception.camera_model import Intrinsics
from perception.geometry import Mount, Pose
from perception.pipeline.camera import angle_variances, predicted_direction
from perception.pipeline.config import PerceptionConfig
from perception.pipeline.interfaces import DistanceEstimator
from perception.pipeline.records import CameraObservation, GroundCameraReading
from perception.tracking import Track, camera_measurement
from perception.types import Detection, ImagePatch
from perception.validation import is_finite_number

_LEVEL = Mount()  # the optical axis along the head's forward axis, no offset

READING_TOLERANCE_S = 0.05
"""Largest difference (s) between a ground camera's frame time and its encoder reading's."""


def check_ground_frame(t: float, detections: Sequence[Detection], reading: GroundCameraReading,
                       intrinsics: Intrinsics, crops: Sequence[ImagePatch | None] | None) -> None:
    """A ground-camera frame's inputs as :meth:`Perception.update_ground_camera` takes them (ValueError naming
    the field otherwise)."""
    if not is_finite_number(t):
        raise ValueError(f"t: {t!r} is not allowed; expected the frame's finite time stamp in seconds")
    if not isinstance(reading, GroundCameraReading):
        raise ValueError(f"reading: {reading!r} is not allowed; expected a GroundCameraReading")
    if abs(reading.t - t) > READING_TOLERANCE_S:
        raise ValueError(f"reading.t: {reading.t!r} is not allowed for a frame at t={t!r}; expected within "
                         f"{READING_TOLERANCE_S} s (the pipeline does not interpolate the encoders)")
    if not isinstance(intrinsics, Intrinsics):
        raise ValueError(f"intrinsics: {intrinsics!r} is not allowed; expected an Intrinsics")
    if detections is None:
        raise ValueError("detections: None is not allowed; pass [] for a frame without detections")
    for i, det in enumerate(detections):
        if not isinstance(det, Detection):
            raise ValueError(f"detections[{i}]: {type(det).__name__} is not allowed; expected a Detection")
    if crops is not None and len(crops) != len(detections):
        raise ValueError(f"crops: {len(crops)} crops is not allowed for {len(detections)} detections; "
                         "expected one (or None) per detection")


class RepeatGate:
    """Whether a ground-camera detection repeats one of the camera's previous frame along nearly the same line
    of sight (``ground_confirm_deg``, at most ``ground_confirm_s`` earlier): a false alarm does not repeat, a
    target moves a fraction of a degree per frame."""

    def __init__(self) -> None:
        self.previous: tuple[float, np.ndarray] | None = None  # the last frame: time, unit lines of sight

    def repeated(self, t: float, seen: Sequence[CameraObservation | None], config: PerceptionConfig) -> list[bool]:
        """Per detection (``seen``: the converted ones, None where unusable): whether it repeats one of the
        previous frame's; remembers this frame's for the next."""
        dirs = np.array([o.direction for o in seen if o is not None]).reshape(-1, 3)
        prev, self.previous = self.previous, (t, dirs)
        if config.ground_confirm_deg is None:
            return [True] * len(seen)
        if prev is None or not 0 < t - prev[0] <= config.ground_confirm_s or len(prev[1]) == 0:
            return [False] * len(seen)
        cos_max = math.cos(math.radians(config.ground_confirm_deg))
        return [o is not None and bool(np.max(prev[1] @ o.direction) >= cos_max) for o in seen]


def ground_camera_pose(reading: GroundCameraReading) -> Pose:
    """The camera's world pose from its surveyed position and its pan / tilt readings."""
    return _LEVEL.camera_pose(Pose.from_euler(reading.position, 0.0, -reading.tilt, reading.pan))


def convert_ground_detection(det: Detection, reading: GroundCameraReading, intr: Intrinsics, *,
                             config: PerceptionConfig, distance: DistanceEstimator, tracks: Iterable[Track],
                             cam: Pose | None = None) -> CameraObservation | None:
    """One ground-camera detection -> :class:`CameraObservation` (None when its range is unusable).

    Range and σ come from ``distance`` (on the box alone: the ground camera's focal length is far
    outside what a learned regressor was trained on); for a track the radar supports, the range σ is
    multiplied by ``radar_range_priority`` as for the observer camera (the range error is a bias that
    every frame shares)."""
    c = config
    rng_m, sig_m = distance.estimate(det, None, intr)
    if not (math.isfinite(rng_m) and rng_m > 0 and math.isfinite(sig_m) and sig_m > 0) or rng_m > c.max_range_m:
        return None
    u, v = det.center
    fn = pixel_to_angles if c.angle_model == "exact" else approx_pixel_to_angles
    az, el = fn(float(u), float(v), intr)
    var_az, var_el = angle_variances(det, intr, c)
    cam = cam if cam is not None else ground_camera_pose(reading)
    ref = predicted_direction(tracks, det.t, cam, az, el, c.orient_gate_deg)
    if ref is not None and ref[2].updates_by_source.get("radar", 0) >= c.cue_min_updates:
        sig_m *= c.radar_range_priority
    rae = np.array([rng_m, az, el])
    cov = np.diag([sig_m * sig_m, var_az, var_el])
    pointing_var = math.radians(c.ground_pointing_std_deg) ** 2
    m = camera_measurement(det.t, rae, cov, cam, method=c.conversion, attitude=(0.0, -reading.tilt, reading.pan),
                           attitude_cov=np.array([0.0, pointing_var, pointing_var]),
                           position_cov=np.eye(3) * c.ground_position_std_m**2, truth_id=det.truth_id,
                           source="ground_camera")
    direction = (m.z - cam.position) / float(np.linalg.norm(m.z - cam.position))
    return CameraObservation(det, rae, cov, m, None, 1.0, cam.position.copy(), direction)
