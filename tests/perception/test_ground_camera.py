"""The pipeline's ground pan-tilt camera: pose from the encoders, conversion, fusion with the radar, inputs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from perception.camera_model import Intrinsics
from perception.distance.classical import ClassicalDistance
from perception.pipeline import GroundCameraReading, Perception, PerceptionConfig
from perception.pipeline.ground_camera import convert_ground_detection, ground_camera_pose
from perception.tracking import PositionMeasurement
from perception.types import Detection, ImagePatch

INTR = Intrinsics.from_hfov(1920, 1080, 10.0)
CAM = np.array([0.0, 3.0, 4.0])
TARGET = np.array([300.0, -20.0, 34.0])
WIDTH = 0.35  # m, a Phantom


def _pointing(target: np.ndarray) -> tuple[float, float]:
    d = target - CAM
    return math.atan2(d[1], d[0]), math.atan2(d[2], math.hypot(d[0], d[1]))


def _detection(t: float, reading: GroundCameraReading, target: np.ndarray, rng: np.random.Generator,
               truth_pan_tilt: tuple[float, float]) -> Detection:
    """The box the target makes in the camera as it truly points (the reading may be biased)."""
    true = ground_camera_pose(GroundCameraReading(t, CAM, *truth_pan_tilt))
    x, y, z = true.apply_inverse(target)
    u, v = INTR.cx + INTR.fx * x / z + rng.normal(0, 0.5), INTR.cy + INTR.fy * y / z + rng.normal(0, 0.5)
    half = 0.5 * INTR.fx * WIDTH / z
    return Detection((u - half, v - 0.6 * half, u + half, v + 0.6 * half), 0.9, t, truth_id=1)


def test_pose_follows_pan_and_tilt():
    north = ground_camera_pose(GroundCameraReading(0.0, CAM, math.radians(90.0), 0.0))
    np.testing.assert_allclose(north.rotation[:, 2], [0.0, 1.0, 0.0], atol=1e-12)  # optical axis
    up = ground_camera_pose(GroundCameraReading(0.0, CAM, 0.0, math.radians(30.0)))
    np.testing.assert_allclose(up.rotation[:, 2], [math.cos(math.radians(30)), 0.0, math.sin(math.radians(30))],
                               atol=1e-12)
    assert up.rotation[2, 1] < 0  # image y (down) points below the horizon: the image is upright
    np.testing.assert_allclose(up.position, CAM)


def test_a_centred_detection_is_measured_on_the_optical_axis_with_the_encoder_sigma_across():
    pan, tilt = _pointing(TARGET)
    reading = GroundCameraReading(1.0, CAM, pan, tilt)
    half = 0.5 * INTR.fx * 0.5 / 300.0  # the classical method's assumed 0.5 m at 300 m
    det = Detection((INTR.cx - half, INTR.cy - half, INTR.cx + half, INTR.cy + half), 0.9, 1.0)
    cfg = PerceptionConfig(ground_pointing_std_deg=0.05, ground_position_std_m=0.0)
    o = convert_ground_detection(det, reading, INTR, config=cfg, distance=ClassicalDistance(cfg.distance), tracks=[])
    assert o is not None and o.measurement.source == "ground_camera"
    axis = (TARGET - CAM) / np.linalg.norm(TARGET - CAM)
    np.testing.assert_allclose(o.direction, axis, atol=1e-9)
    np.testing.assert_allclose(o.measurement.origin, CAM)
    assert o.rae[0] == pytest.approx(300.0, rel=0.02)
    # across the line of sight: range x encoder sigma (the pixel error adds a little on top)
    across = np.cross(axis, [0.0, 0.0, 1.0])
    across /= np.linalg.norm(across)
    sd = math.sqrt(across @ o.measurement.R @ across)
    assert 300.0 * math.radians(0.05) <= sd <= 1.3 * 300.0 * math.radians(0.05)
    along = math.sqrt(axis @ o.measurement.R @ axis)
    assert along > 50 * sd  # a monocular range: the long thin ellipsoid


def _fly(ground: bool, seed: int, config: PerceptionConfig | None = None, blind: bool = False
         ) -> tuple[np.ndarray, Perception]:
    """A hovering target 300 m off: radar scans at 5 Hz (σ 2 m in range, 3 m across, 6 m vertical) and, with
    ``ground``, a ground camera pointed by the belief at 10 Hz with a 0.05 deg encoder bias (``blind``: its
    frames hold no detection). Returns the belief's errors (world axes) over the last 4 of 8 s."""
    rng, pixels = np.random.default_rng(seed), np.random.default_rng(seed + 100)  # the same radar noise either way
    per = Perception(config or PerceptionConfig(motion="cv"))
    bias = pixels.normal(0.0, math.radians(0.05), 2)
    R = np.diag([2.0**2, 3.0**2, 6.0**2])
    pan_tilt = _pointing(TARGET + np.array([0.0, 5.0, 4.0]))  # a few metres off, as a first cue would be
    errors = []
    for k in range(1, 241):  # 30 Hz
        t = k / 30.0
        if k % 6 == 0:
            z = TARGET + rng.multivariate_normal(np.zeros(3), R)
            per.update_radar(t, [PositionMeasurement(t, z, R, "radar", 1)])
        if ground and k % 3 == 0:
            reading = GroundCameraReading(t, CAM, pan_tilt[0] + bias[0], pan_tilt[1] + bias[1])
            dets = [] if blind else [_detection(t, reading, TARGET, pixels, pan_tilt)]
            per.update_ground_camera(t, dets, reading, INTR)
        est = per.estimate(t)
        if est is not None:
            pan_tilt = _pointing(est.position)  # the head follows the belief
            if t > 4.0:
                errors.append(est.position - TARGET)
    return np.array(errors), per


def test_the_ground_camera_shrinks_the_cue_across_the_line_of_sight():
    without = np.vstack([_fly(False, s)[0] for s in range(4)])  # the same radar noise as with the camera
    with_camera, per = _fly(True, 0)
    with_camera = np.vstack([with_camera] + [_fly(True, s)[0] for s in range(1, 4)])
    assert len(without) > 400 and len(with_camera) > 400
    vertical = [math.sqrt(np.mean(e[:, 2] ** 2)) for e in (without, with_camera)]
    across = [math.sqrt(np.mean(e[:, 1] ** 2)) for e in (without, with_camera)]
    assert vertical[1] < 0.35 * vertical[0]
    assert across[1] < 0.6 * across[0]
    # the range stays the radar's: the camera's assumed-width range must not drag it
    rng_err = [math.sqrt(np.mean(e[:, 0] ** 2)) for e in (without, with_camera)]
    assert rng_err[1] < 1.2 * rng_err[0]
    track = per.best_track()
    assert track is not None and track.updates_by_source["ground_camera"] > 50
    assert per.estimate(8.0).source == "fused"


def test_turned_off_it_changes_nothing():
    off = PerceptionConfig(motion="cv", use_ground_camera=False)
    a, per = _fly(True, 2, off)
    b, _ = _fly(False, 2, off)
    assert per.best_track().updates_by_source["ground_camera"] == 0
    np.testing.assert_array_equal(a, b)


def test_a_camera_that_sees_nothing_leaves_the_radar_track_alone():
    """A tree in front of the lens, fog, a target of a few pixels: its empty frames count no misses."""
    radar_only, _ = _fly(False, 5)
    blind, per = _fly(True, 5, blind=True)
    assert len(radar_only) == 120 and per.best_track() is not None
    np.testing.assert_array_equal(blind, radar_only)


def test_it_starts_no_track_of_its_own():
    """Its frames count no misses, so a track it began would never end: only the others start tracks."""
    per = Perception()
    pan, tilt = _pointing(TARGET)
    rng = np.random.default_rng(1)
    for k in range(30):
        t = 0.1 * k
        reading = GroundCameraReading(t, CAM, pan, tilt)
        per.update_ground_camera(t, [_detection(t, reading, TARGET, rng, (pan, tilt))], reading, INTR)
    assert per.tracks.tracks == [] and per.estimate(3.0) is None
    with pytest.raises(ValueError, match="reading.t"):
        per.update_ground_camera(5.0, [], GroundCameraReading(4.0, CAM, pan, tilt), INTR)


def _false_alarm(t: float, rng: np.random.Generator) -> Detection:
    u, v = rng.uniform(100, 1820), rng.uniform(100, 980)
    return Detection((u - 6, v - 4, u + 6, v + 4), 0.6, t, truth_id=-1)


def test_a_false_alarm_that_does_not_repeat_is_not_used():
    """The target hidden from the ground camera (a roof in the way): only clutter in its frames."""
    R = np.diag([2.0**2, 3.0**2, 6.0**2])
    pan, tilt = _pointing(TARGET)
    used = {}
    for confirm in (0.5, None):
        per = Perception(PerceptionConfig(ground_confirm_deg=confirm))
        rng = np.random.default_rng(3)
        n = 0
        for k in range(1, 61):
            t = k / 10
            if k % 2 == 0:
                per.update_radar(t, [PositionMeasurement(t, TARGET + rng.normal(0, 1, 3), R, "radar", 1)])
            reading = GroundCameraReading(t, CAM, pan, tilt)
            res = per.update_ground_camera(t, [_false_alarm(t, rng) for _ in range(2)], reading, INTR)
            n += sum(o.track_id is not None for o in res.observations)
        used[confirm] = n
    assert used[0.5] == 0 and used[None] > 0  # without the check some land in the track's gate and move it
    # the target itself repeats frame to frame, and is used from its second frame on
    per = Perception()
    rng = np.random.default_rng(0)
    for k in range(4):
        per.update_radar(0.2 * k, [PositionMeasurement(0.2 * k, TARGET, R, "radar", 1)])
    counts = []
    for k in range(5):
        t = 1.0 + 0.1 * k
        reading = GroundCameraReading(t, CAM, pan, tilt)
        dets = [_detection(t, reading, TARGET, rng, (pan, tilt)), _false_alarm(t, rng)]
        counts.append(len(per.update_ground_camera(t, dets, reading, INTR).observations))
    assert counts == [0, 1, 1, 1, 1]
    assert per.tracks.tracks[0].updates_by_source["ground_camera"] == 4


class _Loaded:
    """A payload classifier that always says 'loaded' with 0.9."""

    def prob_loaded(self, crop: ImagePatch) -> float:
        return 0.9


def _one_frame(per: Perception, crops: bool) -> None:
    R = np.diag([2.0**2, 3.0**2, 6.0**2])
    for k in range(3):
        per.update_radar(0.2 * k, [PositionMeasurement(0.2 * k, TARGET, R, "radar", 1)])
    pan, tilt = _pointing(TARGET)
    rng = np.random.default_rng(0)
    for k in range(4):  # the first frame's detection has no predecessor to repeat: it counts from the second
        t = 0.4 + 0.1 * k
        reading = GroundCameraReading(t, CAM, pan, tilt)
        det = _detection(t, reading, TARGET, rng, (pan, tilt))
        patch = ImagePatch(np.zeros((24, 24, 3), np.uint8), det.box[0], det.box[1], det.box)
        per.update_ground_camera(t, [det], reading, INTR, crops=[patch] if crops else None)


@pytest.mark.parametrize("ground_payload", [True, False])
def test_ground_crops_feed_the_payload_belief_when_asked(ground_payload):
    per = Perception(PerceptionConfig(ground_payload=ground_payload), payload=_Loaded())
    _one_frame(per, crops=True)
    track = per.tracks.tracks[0]
    assert track.updates_by_source["ground_camera"] == 3
    p = per.payload_prob(track)
    assert (p > 0.95) if ground_payload else (p == 0.5)
    without_crops = Perception(PerceptionConfig(), payload=_Loaded())
    _one_frame(without_crops, crops=False)
    assert without_crops.payload_prob(without_crops.tracks.tracks[0]) == 0.5


def test_bad_inputs_name_the_field():
    per = Perception()
    reading = GroundCameraReading(0.0, CAM, 0.0, 0.0)
    with pytest.raises(ValueError, match="reading"):
        per.update_ground_camera(0.0, [], (0.0, 0.0), INTR)
    with pytest.raises(ValueError, match="intrinsics"):
        per.update_ground_camera(0.0, [], reading, None)
    with pytest.raises(ValueError, match="detections"):
        per.update_ground_camera(0.0, None, reading, INTR)
    with pytest.raises(ValueError, match=r"detections\[0\]"):
        per.update_ground_camera(0.0, ["box"], reading, INTR)
    with pytest.raises(ValueError, match="crops"):
        per.update_ground_camera(0.0, [], reading, INTR, crops=[None])
    with pytest.raises(ValueError, match="GroundCameraReading.tilt"):
        GroundCameraReading(0.0, CAM, 0.0, 2.0)
    with pytest.raises(ValueError, match="GroundCameraReading.position"):
        GroundCameraReading(0.0, (0.0, 1.0), 0.0, 0.0)
    with pytest.raises(ValueError, match="GroundCameraReading.pan"):
        GroundCameraReading(0.0, CAM, math.nan, 0.0)
