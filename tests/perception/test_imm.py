"""The CV + hover IMM: equal to filterpy's IMMEstimator, mode switching, coasting a hover, late
measurements, configuration and track management."""

from __future__ import annotations

import numpy as np
import pytest
from filterpy.kalman import IMMEstimator, KalmanFilter
from hypothesis import given, settings
from hypothesis import strategies as st

from perception.pipeline import PerceptionConfig
from perception.tracking import (
    IMMKF,
    ConstantVelocityKF,
    KalmanConfig,
    PositionMeasurement,
    TrackManager,
    TrackManagerConfig,
    make_filter,
    process_noise,
)
from perception.tracking.imm import transition_matrix
from perception.validation import ConfigError

PIPELINE_ACCEL_STD = PerceptionConfig().accel_std
"""The white-noise acceleration σ the perception pipeline gives its tracker (m/s²)."""


def _filterpy_imm(cfg: KalmanConfig, dt: float, z0: np.ndarray, R: np.ndarray) -> IMMEstimator:
    """filterpy's IMMEstimator with the same two models, started like IMMKF from ``z0``."""
    filters = []
    for model in ("cv", "hover"):
        kf = KalmanFilter(dim_x=6, dim_z=3)
        kf.H = np.hstack([np.eye(3), np.zeros((3, 3))])
        kf.R = R.copy()
        F = np.zeros((6, 6))
        F[:3, :3] = np.eye(3)
        if model == "cv":
            F[:3, 3:] = dt * np.eye(3)
            F[3:, 3:] = np.eye(3)
            kf.Q = process_noise(dt, cfg.accel_std)
        else:
            kf.Q = np.diag([cfg.hover_position_std**2 * dt] * 3 + [cfg.hover_speed_std**2] * 3)
        kf.F = F
        kf.x = np.concatenate([z0, np.zeros(3)]).reshape(6, 1)
        P = np.zeros((6, 6))
        P[:3, :3] = R
        P[3:, 3:] = cfg.init_speed_std**2 * np.eye(3)
        kf.P = P
        filters.append(kf)
    p = cfg.initial_hover_probability
    return IMMEstimator(filters, np.array([1.0 - p, p]), transition_matrix(dt, cfg.mean_move_s, cfg.mean_hover_s))


def _fly_then_hover(t: float) -> np.ndarray:
    """3 m/s east for 3 s, then a hover at (9, 1, 30)."""
    return np.array([3.0 * min(t, 3.0), 1.0, 30.0])


def test_imm_equals_filterpys_imm_estimator() -> None:
    cfg = KalmanConfig(motion="imm", clamp_speed=False, min_mode_probability=1e-12, gate_probability=1 - 1e-9)
    rng = np.random.default_rng(0)
    dt, R = 0.1, np.diag([0.5, 0.3, 0.4])
    zs = [_fly_then_hover(k * dt) + rng.multivariate_normal(np.zeros(3), R) for k in range(80)]
    ours = IMMKF(cfg)
    for k, z in enumerate(zs):
        assert ours.process(PositionMeasurement(k * dt, z, R, "radar")).accepted
    ref = _filterpy_imm(cfg, dt, zs[0], R)
    for z in zs[1:]:
        ref.predict()
        ref.update(z.reshape(3, 1))
    np.testing.assert_allclose(ours.x, ref.x.ravel(), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(ours.P, ref.P, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(list(ours.mode_probabilities.values()), ref.mu, rtol=1e-9, atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(st.floats(1e-3, 100.0), st.floats(0.5, 60.0), st.floats(0.5, 60.0))
def test_transition_matrix_is_a_markov_chain(dt: float, move_s: float, hover_s: float) -> None:
    M = transition_matrix(dt, move_s, hover_s)
    np.testing.assert_allclose(M.sum(axis=1), 1.0, rtol=1e-12)
    assert np.all(M >= 0.0)
    # the stationary distribution is the fraction of time spent in each mode
    stationary = np.array([move_s, hover_s]) / (move_s + hover_s)
    np.testing.assert_allclose(stationary @ M, stationary, rtol=1e-9, atol=1e-12)
    # chaining two steps is one step of the summed length (a continuous-time chain)
    np.testing.assert_allclose(M @ transition_matrix(dt, move_s, hover_s), transition_matrix(2 * dt, move_s, hover_s),
                               rtol=1e-9, atol=1e-12)
    # short steps rarely switch: P(switch) ~ dt / sojourn
    assert transition_matrix(1e-3, move_s, hover_s)[0, 1] == pytest.approx(1e-3 / move_s, rel=1e-2)


def test_mode_probabilities_follow_the_motion() -> None:
    rng = np.random.default_rng(1)
    dt, R = 1 / 30, np.diag([0.05, 0.05, 0.05])
    kf = IMMKF(KalmanConfig(motion="imm"))
    p_hover = []
    for k in range(int(8.0 / dt)):
        t = k * dt
        kf.process(PositionMeasurement(t, rng.multivariate_normal(_fly_then_hover(t), R), R))
        p_hover.append(kf.mode_probabilities["hover"])
    p_hover = np.array(p_hover)
    floor = KalmanConfig().min_mode_probability
    assert p_hover[int(1.5 / dt):int(3.0 / dt)].mean() < floor + 0.05  # flying at 3 m/s: constant velocity
    assert p_hover[int(5.0 / dt):].mean() > 1.0 - floor - 0.05  # hovering
    assert np.linalg.norm(kf.velocity) < 0.2


def _hover_coast_error(motion: str, seed: int) -> float:
    """RMS position error (m) of a hovering target seen by a precise camera once every 2 s and by a
    coarse radar at 10 Hz (the 100 m hover, where the detector rarely fires), after 10 s."""
    rng = np.random.default_rng(seed)
    truth = np.array([100.0, 5.0, 30.0])
    Rc, Rr = np.diag([4.0, 0.0004, 0.0004]), np.diag([4.0, 2.0, 2.0])
    kf = make_filter(KalmanConfig(motion=motion, accel_std=PIPELINE_ACCEL_STD))
    err = []
    for k in range(300):
        t = 0.1 * k
        sway = 0.05 * np.array([np.sin(0.3 * t), np.cos(0.2 * t), 0.0])  # a real hover is never perfectly still
        kf.process(PositionMeasurement(t, rng.multivariate_normal(truth + sway, Rr), Rr, "radar"))
        if k % 20 == 0:
            kf.process(PositionMeasurement(t + 0.01, rng.multivariate_normal(truth + sway, Rc), Rc, "camera"))
        if t >= 10.0:
            err.append(kf.x[1:3] - (truth + sway)[1:3])  # cross-range: what the angles see
    return float(np.sqrt(np.mean(np.sum(np.square(err), axis=1))))


def test_imm_coasts_a_hover_between_camera_fixes_better_than_cv() -> None:
    cv = np.mean([_hover_coast_error("cv", s) for s in range(3)])
    imm = np.mean([_hover_coast_error("imm", s) for s in range(3)])
    assert imm < 0.5 * cv, (imm, cv)


def test_imm_out_of_order_equals_in_order() -> None:
    rng = np.random.default_rng(4)
    Rc, Rr = np.diag([0.2, 0.2, 0.1]), np.diag([4.0, 4.0, 9.0])
    ms = [PositionMeasurement(k / 30, rng.multivariate_normal(_fly_then_hover(k / 30), Rc), Rc, "camera")
          for k in range(150)]
    ms += [PositionMeasurement(0.013 + 0.2 * k, rng.multivariate_normal(_fly_then_hover(0.013 + 0.2 * k), Rr), Rr,
                               "radar") for k in range(25)]
    ms.sort(key=lambda m: m.t)
    ref = IMMKF(KalmanConfig(motion="imm"))
    for m in ms:
        ref.process(m)
    late = IMMKF(KalmanConfig(motion="imm"))
    for m in sorted(ms, key=lambda m: m.t + (0.25 if m.source == "radar" else 0.0)):
        late.process(m)
    np.testing.assert_allclose(late.x, ref.x, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(late.P, ref.P, rtol=1e-10, atol=1e-10)
    assert late.mode_probabilities == pytest.approx(ref.mode_probabilities, rel=1e-10)
    assert late.n_updates == ref.n_updates
    # prediction does not change the filter and spreads the covariance
    x, P = ref.predicted(ref.t + 1.0)
    assert np.trace(P[:3, :3]) > np.trace(ref.P[:3, :3])
    np.testing.assert_allclose(ref.predicted(ref.t)[0], ref.x)


def test_imm_gates_a_jump_like_the_cv_filter() -> None:
    R = np.eye(3) * 0.1
    kf = IMMKF(KalmanConfig(motion="imm"))
    for k in range(30):
        kf.process(PositionMeasurement(k * 0.1, np.array([10.0, 0.0, 30.0]), R))
    res = kf.process(PositionMeasurement(3.0, np.array([25.0, 0.0, 30.0]), R))
    assert not res.accepted and res.reason in ("gate", "speed", "accel")


def test_imm_configuration_and_factory() -> None:
    assert type(make_filter(KalmanConfig())) is ConstantVelocityKF
    assert type(make_filter(KalmanConfig.preset("imm"))) is IMMKF
    with pytest.raises(ConfigError, match="hot_path"):
        KalmanConfig(motion="imm", hot_path="filterpy")
    with pytest.raises(ConfigError, match="kalman.motion"):
        TrackManagerConfig.from_dict({"kalman": {"motion": "singer"}})
    with pytest.raises(ConfigError, match="mean_hover_s"):
        KalmanConfig(motion="imm", mean_hover_s=0.0)
    tm = TrackManager(TrackManagerConfig.from_dict({"kalman": {"motion": "imm"}, "confirm_m": 2, "confirm_n": 3}))
    R = np.eye(3) * 0.1
    for k in range(5):
        tm.step(k * 0.1, [PositionMeasurement(k * 0.1, np.array([10.0, 0.0, 30.0]), R)])
    (track,) = tm.confirmed_tracks()
    assert isinstance(track.kf, IMMKF) and track.kf.mode_probabilities["hover"] > 0.5


def _radial_departure_error(cfg: KalmanConfig) -> tuple[float, int]:
    """A target hovers 10 s at 100 m on the x axis, then flies away along the line of sight (6 m/s²
    for 1 s, then 6 m/s). Camera: 30 Hz, 1 cm across the line of sight, 20 m along it; radar: 5 Hz,
    1 m. Returns (range error 4 s after the departure, radar returns rejected after it)."""
    rng = np.random.default_rng(3)
    Rc, Rr = np.diag([400.0, 1e-4, 1e-4]), np.eye(3)
    kf = make_filter(cfg)
    rejected = 0
    for k in range(int(15.0 * 30)):
        t = k / 30
        s = max(t - 10.0, 0.0)
        x = 100.0 + (3.0 * s * s if s < 1.0 else 3.0 + 6.0 * (s - 1.0))
        truth = np.array([x, 0.0, 30.0])
        kf.process(PositionMeasurement(t, rng.multivariate_normal(truth, Rc), Rc, "camera"))
        if k % 6 == 0:
            res = kf.process(PositionMeasurement(t + 0.001, rng.multivariate_normal(truth, Rr), Rr, "radar"))
            rejected += (t > 10.0) and not res.accepted
    return abs(kf.x[0] - truth[0]), rejected


def test_a_target_leaving_a_hover_along_the_line_of_sight_keeps_its_radar_range() -> None:
    """The camera cannot see the departure (it is along its line of sight); the radar ranges must keep
    gating in although the hover model had the range pinned (with the pipeline's accel_std)."""
    err, rejected = _radial_departure_error(KalmanConfig(motion="imm", accel_std=PIPELINE_ACCEL_STD))
    assert err < 2.0 and rejected <= 2, (err, rejected)


def test_a_target_leaving_its_hover_is_followed_not_gated_out() -> None:
    """Precise measurements (1 cm) of a target that hovers 5 s, then accelerates at 2 m/s²: the
    hover-dominated mixture alone would gate the first moving frames out and lose the target."""
    R = np.eye(3) * 1e-4
    kf = IMMKF(KalmanConfig(motion="imm"))
    rejected, err = 0, []
    for k in range(int(8.0 * 30)):
        t = k / 30
        moving = max(t - 5.0, 0.0)
        truth = np.array([50.0 + moving**2, 0.0, 30.0])  # a = 2 m/s² along x
        res = kf.process(PositionMeasurement(t, truth, R))
        rejected += not res.accepted
        err.append(np.linalg.norm(kf.x[:3] - truth))
    assert rejected == 0
    assert max(err[-30:]) < 0.05
    assert kf.mode_probabilities["cv"] > 0.85


def test_quiet_cv_second_model_keeps_the_velocity_the_hover_model_drops() -> None:
    x = np.array([10.0, 0.0, 30.0, 2.0, 0.0, 0.0])
    P = np.eye(6) * 0.01
    hover = IMMKF(KalmanConfig(motion="imm"))._hover_predict(x, P, 1.0)
    quiet = IMMKF(KalmanConfig(motion="imm", hover_accel_std=0.3))._hover_predict(x, P, 1.0)
    np.testing.assert_allclose(hover[0], [10.0, 0.0, 30.0, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(quiet[0], [12.0, 0.0, 30.0, 2.0, 0.0, 0.0])
    np.testing.assert_allclose(quiet[1][3, 3], 0.01 + 0.3**2, rtol=1e-9)  # P_vv + σ_a²·dt²


def _turn_errors(accel_std: float, seed: int) -> tuple[int, float]:
    """A target at 25 m flies across the line of sight at 6 m/s and turns 90° away at 15 m/s² (the
    chase target at a waypoint), seen by a precise camera: 30 Hz, 2 cm across the line of sight, 2 m
    along it. Returns (camera measurements gated out, largest cross-range error after the turn began)."""
    rng = np.random.default_rng(seed)
    v, a = 6.0, 15.0
    r = v * v / a
    t_turn, t_len = 3.0, 0.5 * np.pi * r / v
    centre = np.array([25.0 + r, -18.0 + v * t_turn, 30.0])

    def truth(t: float) -> np.ndarray:
        if t < t_turn:
            return np.array([25.0, -18.0 + v * t, 30.0])
        if t < t_turn + t_len:
            ph = (t - t_turn) * v / r
            return centre + r * np.array([-np.cos(ph), np.sin(ph), 0.0])
        return centre + np.array([v * (t - t_turn - t_len), r, 0.0])

    kf = IMMKF(KalmanConfig(motion="imm", accel_std=accel_std))
    rejected, worst = 0, 0.0
    for k in range(int(6.0 * 30)):
        t = k / 30
        p = truth(t)
        u = p / np.linalg.norm(p)
        a1 = np.cross(u, [0.0, 0.0, 1.0])
        a1 /= np.linalg.norm(a1)
        basis = np.stack([a1, np.cross(u, a1), u], axis=1)
        R = basis @ np.diag([0.02**2, 0.02**2, 2.0**2]) @ basis.T
        rejected += not kf.process(PositionMeasurement(t, rng.multivariate_normal(p, R), R, "camera")).accepted
        if t >= t_turn:
            e = kf.x[:3] - p
            worst = max(worst, float(np.linalg.norm(e - (e @ u) * u)))
    return rejected, worst


def test_the_pipelines_tracker_follows_a_sharp_turn_seen_by_a_precise_camera() -> None:
    """With the pipeline's process noise the turn is followed; with the earlier 4 m/s² the precise
    angles gate the turning target out and the track coasts off (the chase's worst azimuth errors)."""
    for seed in range(3):
        rejected, worst = _turn_errors(PIPELINE_ACCEL_STD, seed)
        assert rejected <= 1 and worst < 0.25, (seed, rejected, worst)
    rejected, worst = _turn_errors(4.0, 0)
    assert rejected >= 5 and worst > 1.0, (rejected, worst)
