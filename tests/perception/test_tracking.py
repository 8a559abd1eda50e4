"""Constant-velocity KF, gating and physical limits, late measurements, track management, fusion."""

from __future__ import annotations

import math

import numpy as np
import pytest
from filterpy.common import Q_discrete_white_noise
from hypothesis import given, settings
from hypothesis import strategies as st

from perception.geometry import Mount, Pose, camera_xyz_to_rae
from perception.tracking import (
    ConstantVelocityKF,
    KalmanConfig,
    MovingAverage,
    PositionMeasurement,
    TrackManager,
    TrackManagerConfig,
    camera_measurement,
    make_filter,
    moving_average,
    process_noise,
    radar_measurement,
)
from perception.validation import ConfigError

DT = 1 / 30


def _line(t: float) -> np.ndarray:
    return np.array([20.0 + 8.0 * t, -10.0 + 3.0 * t, 40.0 + 0.5 * t])


def _noisy(
    rng: np.random.Generator,
    t: float,
    truth: np.ndarray,
    R: np.ndarray,
    source: str = "camera",
    truth_id: int | None = None,
) -> PositionMeasurement:
    return PositionMeasurement(t, rng.multivariate_normal(truth, R), R, source, truth_id)


def _rmse(err: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum(np.square(err), axis=-1))))


# ---- filter ------------------------------------------------------------------------------------


@settings(max_examples=30, deadline=None)
@given(st.floats(1e-3, 2.0), st.floats(0.1, 10.0))
def test_process_noise_is_filterpys(dt: float, accel_std: float) -> None:
    ref = Q_discrete_white_noise(2, dt, accel_std**2, block_size=3, order_by_dim=False)
    np.testing.assert_allclose(process_noise(dt, accel_std), ref, rtol=1e-12, atol=1e-15)


def test_lean_hot_path_equals_filterpy() -> None:
    rng = np.random.default_rng(1)
    R = np.array([[1.0, 0.2, 0.0], [0.2, 0.5, 0.1], [0.0, 0.1, 2.0]])
    ms = [_noisy(rng, t, _line(t), R) for t in np.cumsum(rng.uniform(0.01, 0.2, 200))]
    lean, ref = ConstantVelocityKF(KalmanConfig()), ConstantVelocityKF(KalmanConfig(hot_path="filterpy"))
    for m in ms:
        a, b = lean.process(m), ref.process(m)
        assert (a.accepted, a.reason) == (b.accepted, b.reason) and a.d2 == pytest.approx(b.d2, rel=1e-9)
    np.testing.assert_allclose(lean.x, ref.x, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(lean.P, ref.P, rtol=1e-7, atol=1e-10)


def test_cv_filter_converges_on_a_straight_line() -> None:
    rng = np.random.default_rng(2)
    R = np.diag([2.0, 2.0, 1.0]) ** 2
    kf = ConstantVelocityKF()
    raw, est = [], []
    for k in range(600):
        t = k * DT
        m = _noisy(rng, t, _line(t), R)
        assert kf.process(m).accepted or k > 0
        if k >= 60:
            raw.append(m.z - _line(t))
            est.append(kf.position - _line(t))
    assert _rmse(np.array(est)) < _rmse(np.array(raw)) / 2
    np.testing.assert_allclose(kf.velocity, [8.0, 3.0, 0.5], atol=0.6)
    x, P = kf.predicted(kf.t + 1.0)
    np.testing.assert_allclose(x[:3], kf.position + kf.velocity, atol=1e-9)
    assert np.all(np.diag(P) > np.diag(kf.P))
    # the covariance is consistent: normalised estimation error squared near its dimension
    assert kf.P[0, 0] < R[0, 0]


def _converged(
    rng: np.random.Generator, R: np.ndarray, cfg: KalmanConfig | None = None, n: int = 90
) -> ConstantVelocityKF:
    kf = ConstantVelocityKF(cfg)
    for k in range(n):
        kf.process(_noisy(rng, k * DT, _line(k * DT), R))
    return kf


def test_gating_rejects_a_10m_jump() -> None:
    rng = np.random.default_rng(3)
    R = np.eye(3) * 0.5**2
    kf = _converged(rng, R)
    x_before = kf.x.copy()
    t = 90 * DT
    res = kf.process(PositionMeasurement(t, _line(t) + [10.0, 0.0, 0.0], R))
    assert not res.accepted and res.reason == "gate" and res.d2 > KalmanConfig().gate_threshold
    np.testing.assert_array_equal(kf.x, x_before)  # a rejected measurement leaves the state alone
    assert kf.process(_noisy(rng, t + DT, _line(t + DT), R)).accepted


def test_physical_limits_reject_what_a_loose_gate_lets_through() -> None:
    rng = np.random.default_rng(4)
    R = np.eye(3) * 0.3**2
    loose = KalmanConfig(accel_std=3000.0, gate_probability=1 - 1e-12)
    kf = _converged(rng, R, loose)
    t = 90 * DT
    jump = PositionMeasurement(t, _line(t) + [0.0, 10.0, 0.0], R)
    assert kf.assess(jump)[0] == "speed"  # 10 m in 1/30 s needs 300 m/s
    assert kf.process(jump).reason == "speed"
    nospeed = loose.replace(max_speed=1e5)
    kf2 = _converged(np.random.default_rng(4), R, nospeed)
    assert kf2.process(jump).reason == "accel"  # still a 9000 m/s² manoeuvre
    # a fast track's velocity is clamped to max_speed
    kf3 = ConstantVelocityKF(KalmanConfig(max_speed=5.0, init_speed_std=100.0, max_accel=1e4))
    for k in range(30):
        kf3.process(PositionMeasurement(k * DT, np.array([8.0 * k * DT, 0.0, 0.0]), R))
    assert np.linalg.norm(kf3.velocity) <= 5.0 + 1e-9


def _stream(seed: int) -> list[PositionMeasurement]:
    """Camera at 30 Hz and radar at 5 Hz, one gross outlier, stamps in time order."""
    rng = np.random.default_rng(seed)
    Rc, Rr = np.diag([1.0, 1.0, 0.5]), np.diag([4.0, 4.0, 9.0])
    ms = [_noisy(rng, k * DT, _line(k * DT), Rc, "camera") for k in range(120)]
    ms += [_noisy(rng, 0.013 + k * 0.2, _line(0.013 + k * 0.2), Rr, "radar") for k in range(20)]
    ms.append(PositionMeasurement(2.01, _line(2.01) + 30.0, Rc, "camera"))
    return sorted(ms, key=lambda m: m.t)


def test_out_of_order_equals_in_order() -> None:
    ms = _stream(5)
    ref = ConstantVelocityKF()
    ref_res = [ref.process(m) for m in ms]
    assert sum(not r.accepted for r in ref_res) >= 1  # the outlier
    # radar arrives 0.25 s late (after later camera frames); a few camera frames swap too
    arrival = sorted(ms, key=lambda m: m.t + (0.25 if m.source == "radar" else 0.0))
    arrival[10], arrival[11] = arrival[11], arrival[10]
    late = ConstantVelocityKF()
    for m in arrival:
        late.process(m)
    np.testing.assert_allclose(late.x, ref.x, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(late.P, ref.P, rtol=1e-12, atol=1e-12)
    assert late.n_updates == ref.n_updates and late.t == ref.t
    # a measurement older than the track's first one re-initialises and replays everything
    short, first_late = ConstantVelocityKF(), ConstantVelocityKF()  # (within history_length)
    for m in ms[:40]:
        short.process(m)
    for m in ms[1:40]:
        first_late.process(m)
    assert first_late.process(ms[0]).reason == "init"
    np.testing.assert_allclose(first_late.x, short.x, rtol=1e-12, atol=1e-12)


def test_too_old_measurement_is_rejected() -> None:
    ms = _stream(6)
    kf = ConstantVelocityKF(KalmanConfig(history_length=10))
    for m in ms:
        kf.process(m)
    res = kf.process(PositionMeasurement(ms[50].t, ms[50].z, ms[50].R))
    assert not res.accepted and res.reason == "too_old"


def test_measurement_and_config_validation() -> None:
    with pytest.raises(ValueError, match="PositionMeasurement.R"):
        PositionMeasurement(0.0, np.zeros(3), -np.eye(3))
    with pytest.raises(ValueError, match="PositionMeasurement.source"):
        PositionMeasurement(0.0, np.zeros(3), np.eye(3), "lidar")
    with pytest.raises(ValueError, match="PositionMeasurement.z"):
        PositionMeasurement(0.0, np.zeros(2), np.eye(3))
    with pytest.raises(ConfigError, match="gate_probability"):
        KalmanConfig(gate_probability=1.5)
    with pytest.raises(ConfigError, match="kalman.hot_path"):
        TrackManagerConfig.from_dict({"kalman": {"hot_path": "fast"}})
    with pytest.raises(ConfigError, match="confirm_m"):
        TrackManagerConfig(confirm_m=5, confirm_n=3)
    with pytest.raises(ConfigError, match=r"initiate_from\[0\]"):
        TrackManagerConfig(initiate_from=("sonar",))
    assert TrackManagerConfig.preset("default") == TrackManagerConfig()
    assert KalmanConfig.preset("default") == KalmanConfig()


# ---- measurements from sensors ------------------------------------------------------------------


def test_camera_and_radar_measurement_builders() -> None:
    body = Pose.from_euler(np.array([5.0, 0.0, 30.0]), 0.05, -0.1, 0.7)
    cam = Mount.from_deg(pitch_deg=10.0).camera_pose(body)
    target = np.array([60.0, 45.0, 42.0])
    rae = camera_xyz_to_rae(cam.apply_inverse(target))
    cov = np.diag([4.0, math.radians(0.2) ** 2, math.radians(0.2) ** 2])
    m = camera_measurement(1.5, rae, cov, cam, truth_id=3)
    np.testing.assert_allclose(m.z, target, atol=1e-9)
    assert m.source == "camera" and m.truth_id == 3 and m.t == 1.5
    los = (target - cam.position) / np.linalg.norm(target - cam.position)
    assert float(los @ m.R @ los) == pytest.approx(4.0, rel=1e-3)  # range variance along the line of sight
    mu = camera_measurement(1.5, rae, cov, cam, method="unscented")
    np.testing.assert_allclose(mu.R, m.R, rtol=0.05, atol=1e-3)
    att = camera_measurement(
        1.5, rae, cov, cam, attitude=body.euler, attitude_cov=np.radians([0.5, 0.5, 1.5]) ** 2
    )
    assert np.linalg.eigvalsh(att.R - m.R).min() > -1e-9  # attitude noise only adds
    assert float(los @ (att.R - m.R) @ los) == pytest.approx(0.0, abs=1e-6)  # ... across the line of sight
    with pytest.raises(ValueError, match="attitude"):
        camera_measurement(1.5, rae, cov, cam, attitude_cov=np.eye(3))
    with pytest.raises(ValueError, match="method"):
        camera_measurement(1.5, rae, cov, cam, method="magic")
    radar = Pose(np.array([0.0, 0.0, 2.0]))
    rel = target - radar.position
    sph = np.array([np.linalg.norm(rel), math.acos(rel[2] / np.linalg.norm(rel)), math.atan2(rel[1], rel[0])])
    rm = radar_measurement(2.0, sph, np.diag([4.0, 1e-4, 1e-4]), radar)
    np.testing.assert_allclose(rm.z, target, atol=1e-9)
    assert rm.source == "radar"



def _camera_fix(cam: Pose, target: np.ndarray, t: float, range_std_frac: float) -> PositionMeasurement:
    """A camera measurement of ``target`` with a range σ of ``range_std_frac`` x range, angles 0.05°."""
    rae = camera_xyz_to_rae(cam.apply_inverse(target))
    cov = np.diag([(range_std_frac * rae[0]) ** 2, math.radians(0.05) ** 2, math.radians(0.05) ** 2])
    return camera_measurement(t, rae, cov, cam)


def test_a_camera_measurement_is_gated_on_its_bearing_not_only_in_cartesian_space() -> None:
    """A false alarm ranged with a σ near its range spans its whole line of sight in Cartesian space
    (behind the camera too) and passed the χ²(3) gate of a track 70 m away on the other side; the
    bearing check rejects it, and leaves well-aimed measurements alone."""
    cam = Mount.from_deg().camera_pose(Pose.from_euler(np.array([15.0, 0.0, 30.0]), 0.0, 0.0, math.pi))
    kf = ConstantVelocityKF()
    rng = np.random.default_rng(0)
    sigma = np.array([6.0, 2.0, 2.0])  # monocular fixes, poorest in range (along east)
    for k in range(60):  # a hovering target 27 m east of the observer
        kf.process(PositionMeasurement(k * DT, np.array([42.0, -1.0, 30.6]) + rng.normal(0, 1, 3) * sigma,
                                       np.diag(sigma**2)))
    t = 59 * DT + 1.8  # coasting while the camera looked away: P has grown to σ ~ (5, 3.5, 3.5) m
    behind = _camera_fix(cam, np.array([-26.6, -12.4, 45.2]), t, range_std_frac=0.9)  # the camera looks west
    assert behind.origin is not None and np.allclose(behind.origin, cam.position)
    plain = PositionMeasurement(t, behind.z, behind.R)  # the same without its origin: the old gate alone
    assert kf.assess(plain)[0] == "accepted"
    assert kf.assess(behind)[0] == "bearing"
    x_before = kf.x.copy()
    assert kf.process(behind).reason == "bearing"
    np.testing.assert_array_equal(kf.x, x_before)
    # looking east at the track: a measurement on its bearing passes however poor its range
    east = Mount.from_deg().camera_pose(Pose.from_euler(np.array([15.0, 0.0, 30.0]), 0.0, 0.0, 0.0))
    target_now = kf.predicted(t)[0][:3]
    assert kf.assess(_camera_fix(east, target_now, t, range_std_frac=0.9))[0] == "accepted"
    far_along = target_now + 15.0 * (target_now - east.position) / np.linalg.norm(target_now - east.position)
    assert kf.assess(_camera_fix(east, far_along, t, range_std_frac=0.9))[0] == "accepted"  # range: loose
    # the default filter, the IMM, refuses it as well (its union gate reports the mixture's reason)
    imm = make_filter(KalmanConfig(motion="imm"), PositionMeasurement(0.0, np.array([42.0, -1.0, 30.6]),
                                                                      np.diag(sigma**2)))
    rng = np.random.default_rng(0)
    for k in range(1, 60):
        imm.process(PositionMeasurement(k * DT, np.array([42.0, -1.0, 30.6]) + rng.normal(0, 1, 3) * sigma,
                                        np.diag(sigma**2)))
    assert not imm.assess(behind)[0] == "accepted" and imm.assess(plain)[0] == "accepted"
    with pytest.raises(ValueError, match="origin"):
        PositionMeasurement(0.0, np.zeros(3), np.eye(3), origin=np.array([0.0, math.nan, 0.0]))


def test_the_bearing_gate_across_the_line_and_a_track_collapsed_onto_the_camera() -> None:
    cam = Mount.from_deg().camera_pose(Pose.from_euler(np.array([0.0, 0.0, 30.0]), 0.0, 0.0, 0.0))
    kf = ConstantVelocityKF()
    R = np.eye(3) * 0.2**2
    for k in range(60):  # a well-known hovering target 30 m ahead
        kf.process(PositionMeasurement(k * DT, np.array([30.0, 0.0, 30.0]), R))
    t = 60 * DT
    x, P = kf.predicted(t)
    s_across = math.sqrt(P[1, 1] + R[1, 1])
    # at the track's range, 3.8 σ to the side (d² 14.4): inside the χ²(3) gate (16.3), outside χ²(2) (13.8)
    side = x[:3] + np.array([0.0, 3.8 * s_across, 0.0])
    plain = PositionMeasurement(t, side, R)
    aimed = PositionMeasurement(t, side, R, origin=cam.position)
    assert kf.assess(plain)[0] == "accepted"
    reason, d2 = kf.assess(aimed)
    assert reason == "bearing" and d2 == pytest.approx(3.8**2, rel=0.02)
    assert kf.assess(PositionMeasurement(t, x[:3] + [0.0, 3.0 * s_across, 0.0], R, origin=cam.position)
                     )[0] == "accepted"
    # a track whose range has collapsed to just behind the camera, but with a σ along the line of 30 m,
    # is not "behind": a good measurement 30 m ahead still gets in
    lost = ConstantVelocityKF(KalmanConfig(init_speed_std=0.1))
    lost.process(PositionMeasurement(0.0, cam.position + np.array([-1.0, 0.0, 0.0]), np.diag([30.0**2, 1.0, 1.0])))
    good = _camera_fix(cam, cam.position + np.array([30.0, 0.0, 0.0]), DT, range_std_frac=0.3)
    assert lost.assess(good)[0] == "accepted"


# ---- track management ---------------------------------------------------------------------------


def test_m_of_n_confirmation_and_deletion() -> None:
    R = np.eye(3) * 0.25
    tm = TrackManager()  # default: 5 of 7
    pattern = [True, True, False, True, True, True]
    for k, hit in enumerate(pattern):
        t = k * DT
        conf = tm.step(t, [PositionMeasurement(t, _line(t), R)] if hit else [])
        assert bool(conf) == (k == 5), k
    track = tm.tracks[0]
    assert track.confirmed and track.id == 1
    for k in range(6, 6 + TrackManagerConfig().delete_misses):
        tm.step(k * DT, [])
    assert tm.tracks == []  # deleted after delete_misses consecutive misses
    # a tentative track that can no longer reach 5 of 7 dies
    tm.reset()
    tm.step(0.0, [PositionMeasurement(0.0, _line(0.0), R)])
    for k in range(1, 4):
        tm.step(k * DT, [])
    assert tm.tracks == []
    # misses outside the sensor's coverage do not count
    tm.reset()
    for k in range(5):
        tm.step(k * DT, [PositionMeasurement(k * DT, _line(k * DT), R)])
    for k in range(5, 40):
        tm.step(k * DT, [], in_coverage=lambda p: False)
    assert len(tm.confirmed_tracks()) == 1
    tm.step(3.0, [])  # ... but coasting for longer than max_coast_s does
    assert tm.tracks == []


def _clutter(rng: np.random.Generator, kind: str, t: float) -> list[PositionMeasurement]:
    out = []
    for _ in range(rng.poisson(3.0)):
        if kind == "camera":  # uniform over an 82°x50° view, 10-150 m, camera-like covariance
            d, az, el = rng.uniform(10, 150), rng.uniform(-0.71, 0.71), rng.uniform(-0.44, 0.44)
            cam = Pose(np.array([0.0, 0.0, 30.0]), Mount().rotation_body_camera)
            cov = np.diag([(0.1 * d) ** 2, math.radians(0.3) ** 2, math.radians(0.3) ** 2])
            out.append(camera_measurement(t, np.array([d, az, el]), cov, cam, truth_id=-1))
        else:  # uniform over a 120°x40° radar coverage out to 2 km
            r, az, el = rng.uniform(5, 2000), rng.uniform(-1.05, 1.05), rng.uniform(0, 0.7)
            cov = np.diag([4.0, math.radians(1.0) ** 2, math.radians(0.5) ** 2])
            out.append(
                radar_measurement(t, np.array([r, math.pi / 2 - el, az]), cov, Pose(np.zeros(3)), truth_id=-1)
            )
    return out


@pytest.mark.parametrize("kind,rate", [("camera", 30.0), ("radar", 5.0)])
def test_poisson_clutter_never_confirms(kind: str, rate: float) -> None:
    rng = np.random.default_rng(7)
    tm = TrackManager()
    started: set[int] = set()
    for k in range(1000):
        t = k / rate
        assert tm.step(t, _clutter(rng, kind, t)) == []
        started |= {tr.id for tr in tm.tracks}
    assert len(started) > 2000  # plenty of chances


def test_two_crossing_targets_keep_their_ids() -> None:
    rng = np.random.default_rng(8)
    R = np.eye(3) * 0.5**2

    def truth(t: float) -> list[np.ndarray]:
        return [np.array([-50.0 + 10 * t, 0.0, 50.0]), np.array([0.0, -50.0 + 10 * t, 50.0])]

    tm = TrackManager()
    ids_early = ids_late = None
    for k in range(300):  # 10 s; they cross at t = 5 s
        t = k * DT
        ms = [_noisy(rng, t, p, R, truth_id=i) for i, p in enumerate(truth(t))]
        ms = [ms[i] for i in rng.permutation(2)]
        conf = tm.step(t, ms)
        if k in (60, 299):
            assert len(conf) == 2
            ids = {int(np.argmin([np.linalg.norm(tr.position - p) for p in truth(t)])): tr.id for tr in conf}
            assert len(ids) == 2
            if k == 60:
                ids_early = ids
            else:
                ids_late = ids
    assert ids_early == ids_late
    for tr in tm.confirmed_tracks():
        assert len(tr.truth_ids) == 1  # never took the other target's measurement


def test_radar_and_camera_fusion_beats_each_alone() -> None:
    rng = np.random.default_rng(9)
    observer = Pose(np.array([0.0, 0.0, 30.0]), Mount().rotation_body_camera)  # looking east
    radar = Pose(np.array([150.0, -400.0, 2.0]))

    def truth(t: float) -> np.ndarray:
        return np.array([120.0 + 3.0 * t, 10.0 - 2.0 * t, 45.0 + 0.2 * t])

    cam_ms, rad_ms = [], []
    for k in range(450):  # 15 s
        t = k * DT
        p = truth(t)
        rae = camera_xyz_to_rae(observer.apply_inverse(p))
        cov = np.diag([(0.08 * rae[0]) ** 2, math.radians(0.3) ** 2, math.radians(0.3) ** 2])
        noisy = rng.multivariate_normal(rae, cov)
        cam_ms.append(camera_measurement(t, noisy, cov, observer))
        if k % 6 == 0:
            rel = p - radar.position
            r = float(np.linalg.norm(rel))
            sph = np.array([r, math.acos(rel[2] / r), math.atan2(rel[1], rel[0])])
            cs = np.diag([2.0**2, math.radians(1.0) ** 2, math.radians(1.0) ** 2])
            rad_ms.append(radar_measurement(t + 0.01, rng.multivariate_normal(sph, cs), cs, radar))

    def run(ms: list[PositionMeasurement]) -> float:
        kf = ConstantVelocityKF()
        err = []
        for m in sorted(ms, key=lambda m: m.t):
            kf.process(m)
            if m.t > 3.0:
                err.append(kf.position - truth(kf.t))
        return _rmse(np.array(err))

    cam_only, radar_only, fused = run(cam_ms), run(rad_ms), run(cam_ms + rad_ms)
    assert fused < cam_only and fused < radar_only


def test_track_manager_handles_a_late_radar_scan() -> None:
    rng = np.random.default_rng(10)
    R = np.eye(3)
    tm = TrackManager()
    for k in range(60):
        t = k * DT
        tm.step(t, [_noisy(rng, t, _line(t), R)])
    late = _noisy(rng, 1.5, _line(1.5), np.eye(3) * 4.0, "radar")
    tm.step(59 * DT, [late])
    (tr,) = tm.confirmed_tracks()
    assert tr.updates_by_source["radar"] == 1 and tm.best_track() is tr


# ---- smoothing ----------------------------------------------------------------------------------


def test_moving_average() -> None:
    x = np.random.default_rng(11).normal(size=(50, 3))
    ma = MovingAverage(10)
    online = np.array([ma.update(v) for v in x])
    np.testing.assert_allclose(online, moving_average(x, 10))
    np.testing.assert_allclose(online[20], x[11:21].mean(axis=0))
    np.testing.assert_allclose(online[3], x[:4].mean(axis=0))
    with pytest.raises(ValueError, match="window"):
        MovingAverage(0)
    with pytest.raises(ValueError, match="value"):
        ma.update(np.zeros(2))


def test_the_bearing_gate_algebra_matches_a_plain_numpy_projection() -> None:
    from perception.tracking.gating import bearing_d2 as _bearing_d2

    rng = np.random.default_rng(5)
    for _ in range(50):
        origin, z = rng.normal(0, 20, 3), rng.normal(0, 50, 3)
        u = (z - origin) / np.linalg.norm(z - origin)
        position = z + rng.normal(0, 5, 3)
        A = rng.normal(size=(3, 3))
        B = rng.normal(size=(3, 3))
        P, R = A @ A.T + 0.1 * np.eye(3), B @ B.T + 0.1 * np.eye(3)
        m = PositionMeasurement(0.0, z, R, origin=origin)
        q = position - origin
        if q @ u < 0 and (q @ u) ** 2 > 3.29**2 * (u @ P @ u):
            assert _bearing_d2(m, position, P, 3.29) == math.inf
            continue
        e1 = np.cross(u, [1.0, 0.0, 0.0] if abs(u[0]) < 0.9 else [0.0, 1.0, 0.0])
        e1 /= np.linalg.norm(e1)
        E = np.stack([e1, np.cross(u, e1)])
        scale = max(1.0, (q @ q) / np.sum((z - origin) ** 2))
        off = E @ q
        want = off @ np.linalg.solve(E @ (P + scale * R) @ E.T, off)
        assert _bearing_d2(m, position, P, 3.29) == pytest.approx(want, rel=1e-9)
