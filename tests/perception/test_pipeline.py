"""Perception pipeline on synthetic detections: convergence, clutter rejection, fusion, cue, payload belief."""

from __future__ import annotations

import math

import numpy as np
import pytest

from perception.camera_model import Intrinsics
from perception.geometry import Mount, Pose
from perception.pipeline import NavSample, Perception, PerceptionConfig
from perception.tracking import PositionMeasurement
from perception.types import Detection
from perception.validation import ConfigError

INTR = Intrinsics.from_hfov(1920, 1080, 82.0)
MOUNT = Mount()
OBSERVER = np.array([0.0, 0.0, 30.0])
WIDTH = 0.5
DT = 1 / 30


def _target(t: float) -> np.ndarray:
    return np.array([40.0 + 1.0 * t, -3.0 + 2.0 * t, 31.0])


def _box(p_world: np.ndarray, width_m: float = WIDTH) -> tuple[float, float, float, float]:
    cam = MOUNT.camera_pose(Pose.from_euler(OBSERVER, 0.0, 0.0, 0.0))
    x, y, z = cam.apply_inverse(p_world)
    u, v, w = INTR.cx + INTR.fx * x / z, INTR.cy + INTR.fy * y / z, INTR.fx * width_m / z
    return (u - w / 2, v - 0.3 * w, u + w / 2, v + 0.3 * w)


def _frame(rng: np.random.Generator, t: float, clutter: bool = True, fa_rate: float = 0.3) -> list[Detection]:
    dets = []
    if rng.random() < 0.95:
        x0, y0, x1, y1 = _box(_target(t))
        dx, dy, s = rng.normal(0, 0.5), rng.normal(0, 0.5), 1 + 0.03 * rng.standard_normal()
        cx, cy, hw, hh = (x0 + x1) / 2 + dx, (y0 + y1) / 2 + dy, s * (x1 - x0) / 2, s * (y1 - y0) / 2
        dets.append(Detection((cx - hw, cy - hh, cx + hw, cy + hh), float(rng.uniform(0.6, 0.95)), t, 1))
    for _ in range(rng.poisson(fa_rate)):  # random false alarms: birds, clutter
        u, v, w = rng.uniform(50, 1870), rng.uniform(50, 1030), rng.uniform(6, 20)
        dets.append(Detection((u - w / 2, v - w / 3, u + w / 2, v + w / 3), float(rng.beta(2, 5)), t, -1))
    if clutter:  # a persistent low-confidence false detection (a bright roof edge)
        dets.append(Detection((300.0, 700.0, 312.0, 708.0), float(rng.uniform(0.12, 0.3)), t, -2))
    return dets


def _nav(rng: np.random.Generator, t: float, att_std_deg: float = 0.1) -> NavSample:
    r, p, y = np.radians(rng.normal(0, att_std_deg, 3))
    return NavSample(t, OBSERVER, float(r), float(p), float(y))


def _radar(rng: np.random.Generator, t: float) -> list[PositionMeasurement]:
    R = np.diag([2.0, 2.0, 3.0]) ** 2
    return [PositionMeasurement(t, rng.multivariate_normal(_target(t), R), R, "radar", 1)]


def _config(**kw) -> PerceptionConfig:
    return PerceptionConfig.from_dict({"navigation": "rtk", **kw})


def test_converges_on_synthetic_detections_and_never_trusts_clutter():
    rng = np.random.default_rng(0)
    p = Perception(_config(use_radar=False))
    errors, clutter_trusted = [], 0
    for k in range(150):
        t = k * DT
        p.add_fix(t, OBSERVER)
        res = p.update(t, _frame(rng, t), _nav(rng, t), INTR, MOUNT)
        clutter_trusted += sum(1 for tr in res.tracks if tr.majority_truth_id != 1)
        est = p.estimate(t)
        if t > 2.0:
            assert est is not None and est.confirmed and est.source == "camera"
            errors.append(np.linalg.norm(est.position - _target(t)))
    assert clutter_trusted == 0
    assert max(errors) < 2.5 and float(np.sqrt(np.mean(np.square(errors)))) < 1.2
    # the clutter did form a confirmed tracker track; the confidence test keeps it out
    assert any(tr.confirmed and tr.majority_truth_id == -2 for tr in p.tracks.tracks)
    assert len(p.trusted_tracks()) == 1 and p.best_track().majority_truth_id == 1
    est = p.estimate(150 * DT)
    assert est.in_view and est.detection is not None and est.payload_prob == 0.5


def test_camera_radar_fusion_labels_and_beats_radar_alone_across_range():
    rng = np.random.default_rng(1)
    fused, radar_only = Perception(_config()), Perception(_config(use_camera=False))
    err_f, err_r = [], []
    for k in range(240):
        t = k * DT
        radar = _radar(rng, t) if k % 6 == 0 else None
        for p in (fused, radar_only):
            p.add_fix(t, OBSERVER)
        dets, nav = _frame(rng, t, clutter=False), _nav(rng, t)
        fused.update(t, dets, nav, INTR, MOUNT, radar=radar)
        radar_only.update(t, dets, nav, INTR, MOUNT, radar=radar)
        if t > 3.0:
            ef, er = fused.estimate(t), radar_only.estimate(t)
            err_f.append(ef.position - _target(t))
            err_r.append(er.position - _target(t))
    assert fused.estimate(8.0).source == "fused" and radar_only.estimate(8.0).source == "radar"
    rf, rr = (float(np.sqrt(np.mean(np.sum(np.square(e), axis=1)))) for e in (err_f, err_r))
    assert rf < rr


def test_radar_cue_before_confirmation():
    rng = np.random.default_rng(2)
    p = Perception(_config())
    assert p.estimate(0.0) is None
    p.update_radar(0.0, _radar(rng, 0.0))
    p.update_radar(0.2, _radar(rng, 0.2))
    est = p.estimate(0.2)
    assert est is not None and not est.confirmed and est.source == "radar" and not est.in_view
    assert np.linalg.norm(est.position - _target(0.2)) < 10.0


class _Loaded:
    def prob_loaded(self, crop: np.ndarray) -> float:
        return 0.8


class _TrueRange:
    def estimate(self, det: Detection, crop: np.ndarray | None, intr: Intrinsics) -> tuple[float, float]:
        return float(np.linalg.norm(_target(det.t) - OBSERVER)), 0.3


def test_payload_belief_accumulates_log_odds_and_distance_is_pluggable():
    rng = np.random.default_rng(3)
    p = Perception(_config(use_radar=False), distance=_TrueRange(), payload=_Loaded())
    for k in range(60):
        t = k * DT
        p.add_fix(t, OBSERVER)
        dets = _frame(rng, t, clutter=False, fa_rate=0.0)
        p.update(t, dets, _nav(rng, t), INTR, MOUNT, crops=[np.zeros((8, 8, 3), np.uint8)] * len(dets))
    est = p.estimate(60 * DT)
    assert est.payload_prob > 0.99  # log-odds of 0.8 accumulated (forgetting 0.95)
    assert np.linalg.norm(est.position - _target(60 * DT)) < 1.0  # the plugged-in range is used


class _AimedTrueRange(_TrueRange):
    """Knows where the target images although the box hangs below it (a payload on a tether)."""

    def estimate_aimed(self, det, crop, intr):
        cam = MOUNT.camera_pose(Pose.from_euler(OBSERVER, 0.0, 0.0, 0.0))
        x, y, z = cam.apply_inverse(_target(det.t))
        return (*self.estimate(det, crop, intr), (INTR.cx + INTR.fx * x / z, INTR.cy + INTR.fy * y / z))


def _elevation_error_deg(use_aim_point: bool) -> float:
    """Tracked elevation error when every box is stretched downwards by 0.6 of its width."""
    rng = np.random.default_rng(4)
    p = Perception(_config(use_radar=False, use_aim_point=use_aim_point), distance=_AimedTrueRange())
    for k in range(60):
        t = k * DT
        p.add_fix(t, OBSERVER)
        x0, y0, x1, y1 = _box(_target(t))
        dets = [Detection((x0, y0, x1, y1 + 0.6 * (x1 - x0)), 0.9, t, 1)]
        p.update(t, dets, _nav(rng, t, 0.0), INTR, MOUNT, crops=[np.zeros((8, 8, 3), np.uint8)])
    d = p.estimate(60 * DT).position - OBSERVER
    true = _target(60 * DT) - OBSERVER
    return math.degrees(math.atan2(d[2], math.hypot(d[0], d[1])) - math.atan2(true[2], math.hypot(true[0], true[1])))


def test_angles_are_measured_at_the_estimators_aim_point_when_it_gives_one():
    assert abs(_elevation_error_deg(True)) < 0.02
    # the box centre sits 0.3 box widths below the target: about 0.19 deg at 46 m for a 0.5 m box
    assert _elevation_error_deg(False) < -0.1


def test_aimed_angles_carry_the_aim_points_pixel_error_model():
    from perception.pipeline.camera import angle_variances

    cfg = PerceptionConfig()
    det = Detection((950.0, 530.0, 956.0, 534.0), 0.9, 0.0, 1)  # 6 x 4 px, near the principal point
    centre = np.sqrt(angle_variances(det, INTR, cfg)) * INTR.fx
    aimed = np.sqrt(angle_variances(det, INTR, cfg, aim=(953.0, 532.0))) * INTR.fx
    np.testing.assert_allclose(centre, [math.hypot(0.05 * 6, 1.0), math.hypot(0.05 * 4, 1.0)], rtol=1e-3)
    np.testing.assert_allclose(aimed, [math.hypot(0.04 * 6, 0.5), math.hypot(0.04 * 4, 0.5)], rtol=1e-3)
    # the pinhole derivative is taken at the aim pixel: far off axis the angle per pixel shrinks
    off = np.sqrt(angle_variances(det, INTR, cfg, aim=(1900.0, 532.0))) * INTR.fx
    assert off[0] < 0.8 * aimed[0]


def test_covariance_along_the_predicted_line_of_sight_reduces_the_short_range_bias():
    """Long thin camera ellipsoids whose directions jitter with the attitude noise pull a Cartesian
    filter's range towards the camera; laying them along the predicted line of sight halves that."""
    bias = {}
    for orient in (False, True):
        ranges = []
        for seed in (4, 5):
            rng = np.random.default_rng(seed)
            p = Perception(_config(use_radar=False, orient_by_prediction=orient, navigation="consumer"))
            target = np.array([27.0, 0.0, 30.0])
            for k in range(450):
                t = k * DT
                p.add_fix(t, OBSERVER)
                x0, y0, x1, y1 = _box(target)
                s = 1 + 0.07 * rng.standard_normal()
                cx, hw = (x0 + x1) / 2, s * (x1 - x0) / 2
                det = Detection((cx - hw, y0, cx + hw, y1), 0.9, t, 1)
                p.update(t, [det], _nav(rng, t, att_std_deg=1.5), INTR, MOUNT)
                if t > 5.0:
                    ranges.append(np.linalg.norm(p.estimate(t).position - OBSERVER))
        bias[orient] = float(np.mean(ranges)) / 27.0 - 1.0
    assert bias[False] < -0.03
    assert abs(bias[True]) < 0.7 * abs(bias[False])


def test_bad_inputs_are_rejected_with_the_field_named():
    with pytest.raises(ConfigError, match="use_camera"):
        PerceptionConfig(use_camera=False, use_radar=False)
    with pytest.raises(ConfigError, match="angle_model"):
        PerceptionConfig.from_dict({"angle_model": "fisheye"})
    with pytest.raises(ValueError, match="distance"):
        Perception(distance=object())
    p = Perception()
    nav = NavSample(0.0, OBSERVER, 0.0, 0.0, 0.0)
    det = Detection(_box(_target(0.0)), 0.9, 0.0)
    with pytest.raises(ValueError, match="crops"):
        p.update(0.0, [det], nav, INTR, MOUNT, crops=[])
    with pytest.raises(ValueError, match=r"detections\[0\]"):
        p.update(0.0, [("not", "a", "detection")], nav, INTR, MOUNT)
    with pytest.raises(ValueError, match="NavSample.position"):
        NavSample(0.0, np.array([math.nan, 0.0, 0.0]), 0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="source 'radar'"):
        p.update_radar(0.0, [PositionMeasurement(0.0, np.zeros(3), np.eye(3), "camera")])


def test_camera_measurements_reach_the_tracker_with_their_camera_origin():
    """The bearing gate needs the camera position; the prediction-oriented covariance rebuilds the
    measurement, and must keep it."""
    for orient in (False, True):
        rng = np.random.default_rng(1)
        p = Perception(_config(use_radar=False, orient_by_prediction=orient))
        for k in range(40):
            t = k * DT
            p.add_fix(t, OBSERVER)
            p.update(t, _frame(rng, t, clutter=False, fa_rate=0.0), _nav(rng, t), INTR, MOUNT)
        track = p.best_track()
        assert track is not None
        camera = [m for m, _ in track.kf._hist if m.source == "camera"]
        assert len(camera) > 20, orient
        for m in camera:
            assert m.origin is not None and m.line_of_sight is not None, orient
            assert np.linalg.norm(m.origin - OBSERVER) < 1.0  # the camera, on the observer
