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
from collections.abc import Iterable

import numpy as np

from perception.angles import approx_pixel_to_angles, pixel_to_angles
from perception.camera_model import Intrinsics
from perception.geometry import Mount, Pose
from perception.pipeline.camera import angle_variances, predicted_direction
from perception.pipeline.config import PerceptionConfig
from perception.pipeline.interfaces import DistanceEstimator
from perception.pipeline.records import CameraObservation, GroundCameraReading
from perception.tracking import Track, camera_measurement
from perception.types import Detection

_LEVEL = Mount()  # the optical axis along the head's forward axis, no offset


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
