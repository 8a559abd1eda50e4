"""Camera detections -> world position measurements (steps 2 and 3 of the pipeline), the camera's
coverage for counting misses, and the per-track camera range calibration learnt from radar.

A detection is measured as (range, azimuth, elevation) in the camera frame: angles from the box
centre (:mod:`perception.angles`) or from the estimator's aim point when it gives one, range and σ
from the :class:`DistanceEstimator`, angle σ from a pixel error model; it is then mapped into the
world through the measured pose with the navigation noise folded into R
(:func:`perception.tracking.camera_measurement`). With a track predicted near the detection, the
covariance is laid along the line of sight to that prediction (``orient_by_prediction``) and the
range σ is raised for a radar-supported track (``radar_range_priority``) or replaced by the
calibrated range (``range_calibration``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping

import numpy as np

from perception.angles import approx_pixel_to_angles, pixel_to_angles
from perception.camera_model import Intrinsics
from perception.geometry import Mount, Pose
from perception.pipeline.config import PerceptionConfig
from perception.pipeline.interfaces import AimingDistanceEstimator, DistanceEstimator
from perception.pipeline.records import CameraObservation, NavSample
from perception.pipeline.track_info import TrackInfo
from perception.tracking import PositionMeasurement, Track, camera_measurement
from perception.types import Detection, ImagePatch

OwnState = tuple[np.ndarray, np.ndarray, np.ndarray]


def angle_variances(det: Detection, intr: Intrinsics, config: PerceptionConfig,
                    aim: tuple[float, float] | None = None) -> tuple[float, float]:
    """(azimuth, elevation) variances (rad²) of a detection: the pixel error model of the box centre,
    or of the estimator's aim point ``aim`` = (u, v) when the angles are measured there."""
    c = config
    rel, fixed = (c.center_rel_std, c.center_abs_std_px) if aim is None else (c.aim_rel_std, c.aim_abs_std_px)
    su = math.hypot(rel * det.width, fixed)
    sv = math.hypot(rel * det.height, fixed)
    u, v = det.center if aim is None else aim
    x, y = (u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy
    # exact pinhole derivatives: d(az)/du = 1/(fx(1+x²)), d(el)/dv = sqrt(1+x²)/(fy(1+x²+y²))
    d_az = 1.0 / (intr.fx * (1.0 + x * x))
    d_el = math.sqrt(1.0 + x * x) / (intr.fy * (1.0 + x * x + y * y))
    return (su * d_az) ** 2, (sv * d_el) ** 2


def convert_detection(det: Detection, nav: NavSample, intr: Intrinsics, mount: Mount, *, config: PerceptionConfig,
                      distance: DistanceEstimator, own_state: Callable[[float, NavSample], OwnState | None],
                      tracks: Iterable[Track], info: Mapping[int, TrackInfo], crop: ImagePatch | None = None,
                      cam: Pose | None = None, aimer: AimingDistanceEstimator | None = None
                      ) -> CameraObservation | None:
    """One detection -> :class:`CameraObservation` (None when its range is unusable).

    ``own_state(t, nav)`` is the observer's (position, velocity, position covariance); ``tracks``
    and ``info`` are the current tracks and their bookkeeping (for the prediction-oriented
    covariance and the range calibration); ``cam`` is the camera's world pose when the caller
    has it already; ``aimer`` (the distance estimator itself, when it aims and the config uses
    its aim point) measures range and the angle pixel in one call.
    """
    c = config
    if aimer is not None:
        rng_m, sig_m, (u, v) = aimer.estimate_aimed(det, crop, intr)
    else:
        rng_m, sig_m = distance.estimate(det, crop, intr)
        u, v = det.center
    if not (math.isfinite(rng_m) and rng_m > 0 and math.isfinite(sig_m) and sig_m > 0):
        return None
    if rng_m > c.max_range_m:
        return None
    fn = pixel_to_angles if c.angle_model == "exact" else approx_pixel_to_angles
    az, el = fn(float(u), float(v), intr)
    var_az, var_el = angle_variances(det, intr, c, (float(u), float(v)) if aimer is not None else None)
    rae = np.array([rng_m, az, el])
    cov = np.diag([sig_m * sig_m, var_az, var_el])
    own = own_state(det.t, nav)
    assert own is not None
    if cam is None:
        cam = mount.camera_pose(Pose.from_euler(own[0], nav.roll, nav.pitch, nav.yaw))
    kwargs = {"method": c.conversion, "attitude": (nav.roll, nav.pitch, nav.yaw),
              "range_correlated_share": c.range_correlated_share,
              "attitude_cov": c.navigation.attitude_var,
              "position_cov": own[2] if c.own_position_error == "camera" else None}
    ref = predicted_direction(tracks, det.t, cam, az, el, c.orient_gate_deg)
    scale = 1.0
    if ref is not None:
        tinfo = info.get(ref[2].id)
        if c.range_calibration and tinfo is not None and tinfo.scale_n >= c.calibration_min_samples:
            scale = math.exp(tinfo.log_scale)  # the shared range bias is calibrated away
            bias = float(getattr(distance, "bias_rel_std", 0.0))
            rel = math.sqrt(max((sig_m / rng_m) ** 2 - bias * bias, 0.0) + c.calibrated_range_rel_std**2)
            rng_m *= scale
            sig_m = rng_m * rel
        elif ref[2].updates_by_source.get("radar", 0) >= c.cue_min_updates:
            sig_m *= c.radar_range_priority  # an uncalibrated shared bias must not out-vote the radar range
        rae = np.array([rng_m, az, el])
        cov = np.diag([sig_m * sig_m, var_az, var_el])
    m = camera_measurement(det.t, rae, cov, cam, truth_id=det.truth_id, **kwargs)
    if ref is not None and c.orient_by_prediction:  # covariance along the track's line of sight
        along = camera_measurement(det.t, np.array([rng_m, ref[0], ref[1]]), cov, cam, **kwargs)
        m = PositionMeasurement(m.t, m.z, along.R, "camera", m.truth_id, origin=m.origin, correlated=along.correlated)
    direction = (m.z - cam.position) / float(np.linalg.norm(m.z - cam.position))
    return CameraObservation(det, rae, cov, m, None, scale, cam.position.copy(), direction)


def predicted_direction(tracks: Iterable[Track], t: float, cam: Pose, az: float, el: float, gate_deg: float
                        ) -> tuple[float, float, Track] | None:
    """Camera (azimuth, elevation) of the track predicted closest in angle to (az, el) within the gate
    (``gate_deg``), and that track."""
    best, best_ang = None, math.radians(gate_deg)
    u = np.array([math.cos(el) * math.sin(az), -math.sin(el), math.cos(el) * math.cos(az)])
    for tr in tracks:
        p = cam.apply_inverse(tr.state_at(t)[0][:3])
        n = float(np.linalg.norm(p))
        if n < 1e-6 or p[2] <= 0:
            continue
        ang = math.acos(max(-1.0, min(1.0, float(u @ p) / n)))
        if ang < best_ang:
            best_ang = ang
            best = (math.atan2(p[0], p[2]), math.atan2(-p[1], math.hypot(p[0], p[2])), tr)
    return best


def camera_coverage(cam: Pose, intr: Intrinsics, config: PerceptionConfig, distance: DistanceEstimator
                    ) -> Callable[[np.ndarray], bool]:
    """Whether the camera could have seen a target at a world position: in front, within range, in
    the image and predicted at least ``coverage_min_width_px`` wide."""
    c = config
    width = getattr(getattr(distance, "config", None), "real_width_m", 0.5)

    def covered(p: np.ndarray) -> bool:
        x, y, z = cam.apply_inverse(p).tolist()
        if z <= 0.1 or math.sqrt(x * x + y * y + z * z) > c.max_range_m:
            return False
        u, v = intr.cx + intr.fx * x / z, intr.cy + intr.fy * y / z
        return intr.contains(u, v) and width * intr.fx / z >= c.coverage_min_width_px

    return covered


def calibrate_range(tr: Track, info: TrackInfo, o: CameraObservation, t: float, config: PerceptionConfig) -> None:
    """Learn log(track range / estimator range) from frames whose track range the radar fixes."""
    c = config
    if not c.range_calibration or t - info.last_radar_t > c.calibration_radar_age_s or o.camera_position is None:
        return
    d = tr.position - o.camera_position
    dist = float(np.linalg.norm(d))
    if dist <= 0:
        return
    u = d / dist
    if math.sqrt(max(float(u @ tr.kf.P[:3, :3] @ u), 0.0)) > c.calibration_max_rel_std * dist:
        return
    raw = float(o.rae[0]) / o.range_scale
    info.scale_n += 1
    info.log_scale += (math.log(dist / raw) - info.log_scale) / min(info.scale_n, c.calibration_window)
