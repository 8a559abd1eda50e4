"""Perception: camera detections + navigation readings + radar detections -> tracks (DESIGN step 5–7).

Per camera frame :meth:`Perception.update` takes the frame's detections, the observer's
*measured* navigation at the frame's time (:class:`NavSample`: GNSS position, roll/pitch/yaw;
never the truth), the camera intrinsics and its mount on the body, and optionally the radar
detections that arrived with it. For each detection it

1. gates: confidence below ``min_confidence`` is dropped, as is a range beyond ``max_range_m``;
2. measures (range, azimuth, elevation) in the camera frame: angles from the box centre
   (:mod:`perception.angles`, exact pinhole or the published approximation) or, with an
   :class:`AimingDistanceEstimator` such as the learned regressor's aim head, from where the
   target's centre of mass images; range and σ from a pluggable :class:`DistanceEstimator` (the
   classical focal-length method by default); angle σ from a pixel error model;
3. maps it into the world through the measured pose with the navigation noise folded into R
   (:func:`perception.tracking.camera_measurement`: attitude σ at the measured attitude, the
   own-position σ);
4. feeds the :class:`~perception.tracking.TrackManager` as one scan, counting a miss only for
   tracks the camera could have seen (in the image, in front, predicted box at least
   ``coverage_min_width_px`` wide).

Radar detections (world-frame :class:`~perception.tracking.PositionMeasurement`, ``source='radar'``)
are further scans of the same manager, so camera and radar fuse in one track. A fixed pan-tilt camera
on the ground (:meth:`Perception.update_ground_camera`, a :class:`GroundCameraReading` of its surveyed
position and encoder angles; :mod:`perception.pipeline.ground_camera`) is a third source: its detections
are converted like the observer camera's, from a pose that needs no navigation filter.

**Fusing a good angle with a poor range.** A camera measurement is a long thin ellipsoid: σ of a
few centimetres across the line of sight, metres along it. Four choices keep the
tracker honest with it (each measured on the tracking evaluation, see ``cuav evaluate tracking``):

* ``orient_by_prediction``: the covariance is laid along the line of sight to the track's
  prediction, not along the measured (noisy) one. A Cartesian filter fusing long thin ellipsoids
  whose directions jitter with the attitude noise pulls the range towards the camera, the more the
  longer the ellipsoids (1.5° attitude noise, default classical σ, 27 m: −5 % range; with a 75 %
  range σ: −50 %); laying them along the predicted line of sight removes about half of it.
* ``radar_range_priority``: the classical range error is mostly a bias shared by every frame (the
  assumed target width), so for a radar-supported track the camera range σ is multiplied by this
  factor; otherwise 30 biased camera ranges a second out-vote 5 radar ranges. (``range_calibration``
  instead learns each track's range scale from radar-ranged frames; it lets the camera range dominate
  again and is off by default.)
* ``accel_std`` (8 m/s², above the filter's 2 m/s² default): with the range weakly measured, a
  too-smooth motion model lets the track's range variance collapse while the observer flies past the
  target (bearings-only triangulation with biased bearings), after which radar returns fail the gate;
  and with angles precise to centimetres, a target turning at a waypoint (up to 16 m/s², see
  ``scripts/target_motion.py``) fails the camera gate at 4 m/s² and the track coasts off.
* ``motion='imm'`` (the default; ``'cv'`` for the plain filter) tracks with a constant-velocity
  + hover IMM (:mod:`perception.tracking.imm`): a hovering target keeps its camera angles between
  rare detections (a 3–5 px Phantom at 70–100 m) instead of drifting on radar angles. Each mode is
  floored at 0.1 so that, after a hover, radar ranges of a target flying off along the line of
  sight still gate in (floored at 1e-3 the range went stale for 20 s).

**Own position.** GNSS fixes given to :meth:`Perception.add_fix` and, when available, velocity
measurements given to :meth:`Perception.add_velocity` feed a small constant-velocity filter of the
observer's own position (:class:`OwnStateFilter`, ``own_filter``; a real autopilot's navigation
filter does the same with GNSS Doppler and inertial data). Velocity aiding makes it smooth, so its
error drifts slowly instead of jumping with each fix. Camera measurements are placed from that
estimate and target positions relative to the observer are taken against it; without fixes the
frame's :class:`NavSample` position is used with the configured GNSS σ. The own-position error is
common to every camera measurement, so where it is booked matters (``own_position_error``):

* ``"camera"`` (default, SPEC §4 as published): camera measurements carry the own-position
  covariance and the track lives in the true world frame.
* ``"radar"``: the track lives in the frame of the own-position estimate; camera measurements carry
  only their own errors and radar measurements get the own-position covariance added. Early jumps of
  the own estimate then break camera gating; slightly worse angles in the evaluation.

Either way a track fed by the camera averages that common error down as if each frame's were fresh,
so its covariance is right for the position *relative to* the own estimate, not for the world
position. :class:`TargetEstimate` therefore also carries ``own_position_cov``, the own estimate's
actual error covariance (the filter's own covariance plus the GNSS bias it cannot see, carried by a
consider analysis from ``NavigationNoise.gnss_bias_*``), and ``world_covariance`` adds it: with
consumer GNSS the world belief's NEES was 5.3 (median over 35,890 closed-loop steps; consistent 2.37)
with the filter's covariance and 2.5 with this one (README, "Is the covariance honest?").

**False detections.** Three layers: the tracker's M-of-N confirmation and gating (random false
alarms never line up), a per-detection confidence gate, and a track-level confidence test (SPEC §3
future work): a camera-built track is *trusted* only when the mean detector confidence of its last
``confidence_window`` detections is at least ``confirm_confidence``, or when radar supports it
(``cue_min_updates`` radar updates). Persistent clutter (a bird, a bright roof edge) forms a
confirmed track in the tracker but, detected with low confidence, is never reported. Confidence is
used as a gate, not as a weight on R: a detector's confidence says whether the box is a drone, not
how well it is placed.

**Payload belief.** An optional :class:`PayloadClassifier` scores the crop of each detection
associated with a track; the track's belief is the log-odds sum ``L <- λ·L + logit(p)`` with the
forgetting factor λ = ``payload_forgetting``, reported as ``sigmoid(L)``. Without a classifier (or
crops) the belief stays 0.5.

This package imports neither ``cuav_env`` nor ``policies``: it runs on real camera data as well.
"""

from perception.pipeline.config import NavigationNoise, PerceptionConfig
from perception.pipeline.interfaces import AimingDistanceEstimator, DistanceEstimator, PayloadClassifier
from perception.pipeline.own_state import OwnStateFilter
from perception.pipeline.perception import Perception
from perception.pipeline.records import (
    CameraObservation,
    GroundCameraReading,
    NavSample,
    PerceptionResult,
    TargetEstimate,
)

__all__ = [
    "AimingDistanceEstimator",
    "CameraObservation",
    "DistanceEstimator",
    "GroundCameraReading",
    "NavSample",
    "NavigationNoise",
    "OwnStateFilter",
    "PayloadClassifier",
    "Perception",
    "PerceptionConfig",
    "PerceptionResult",
    "TargetEstimate",
]
