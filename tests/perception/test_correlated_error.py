"""The tracker's Schmidt consider state for a measurement error that persists over frames (a learned range)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from perception.geometry import Pose
from perception.pipeline import PerceptionConfig
from perception.tracking import PositionMeasurement, camera_measurement
from perception.tracking.imm import make_filter, transition_matrix
from perception.tracking.kalman import process_noise
from perception.tracking.kalman_config import KalmanConfig
from perception.validation import ConfigError

TARGET = np.array([40.0, 40.0, 10.0])


def _geometry(share: float):
    """(unit line of sight, white R, correlated part) of a camera at the origin seeing TARGET: range σ 10 %."""
    r = float(np.linalg.norm(TARGET))
    u = TARGET / r
    a = np.cross(u, [0.0, 0.0, 1.0])
    a /= np.linalg.norm(a)
    b = np.cross(u, a)
    sig_r, sig_t = 0.1 * r, 0.002 * r
    R = (1 - share) * sig_r**2 * np.outer(u, u) + sig_t**2 * (np.outer(a, a) + np.outer(b, b))
    return u, R, math.sqrt(share) * sig_r * u


def _monte_carlo(motion: str, tau_model: float | None, *, share: float = 0.6, tau: float = 2.0, runs: int = 60,
                 seconds: float = 6.0, hz: float = 30.0, seed: int = 0) -> tuple[float, float]:
    """(mean position NEES, 3D RMSE) at the end of ``runs`` episodes of a hovering target whose range error
    is white plus a Gauss–Markov part (time constant ``tau``), tracked with ``tau_model`` (None: white)."""
    rng = np.random.default_rng(seed)
    _, R, L = _geometry(share)
    chol = np.linalg.cholesky(R)
    dt = 1.0 / hz
    phi = math.exp(-dt / tau)
    nees, err2 = [], []
    for _ in range(runs):
        kf = make_filter(KalmanConfig(motion=motion, correlation_time_s=tau_model))
        xi = rng.standard_normal()
        for i in range(int(seconds * hz)):
            if i:
                xi = phi * xi + math.sqrt(1 - phi * phi) * rng.standard_normal()
            z = TARGET + chol @ rng.standard_normal(3) + xi * L
            kf.process(PositionMeasurement(i * dt, z, R, "camera", origin=np.zeros(3), correlated=L))
        e = kf.x[:3] - TARGET
        nees.append(float(e @ np.linalg.solve(kf.P[:3, :3], e)))
        err2.append(float(e @ e))
    return float(np.mean(nees)), math.sqrt(float(np.mean(err2)))


@pytest.mark.parametrize("motion", ["cv", "imm"])
def test_consider_state_keeps_the_covariance_honest(motion):
    white_nees, white_rmse = _monte_carlo(motion, None)
    nees, rmse = _monte_carlo(motion, 2.0)
    # taken as white, 180 frames of one persisting error are averaged as if independent: P far too small
    assert white_nees > 8.0
    # considered, the reported covariance covers the actual error (χ²(3) mean 3; the process noise of a
    # hovering target makes it a little conservative)
    assert 1.5 < nees < 4.5
    # and the estimate is not much worse (the IMM gives up 4-10 % here: it no longer averages the hover as white)
    assert rmse < 1.25 * white_rmse


@pytest.mark.parametrize("hot_path", ["lean", "filterpy"])
def test_without_a_correlation_time_the_correlated_part_is_white(hot_path):
    _, R, L = _geometry(0.5)
    rng = np.random.default_rng(1)
    a, b = make_filter(KalmanConfig(hot_path=hot_path)), make_filter(KalmanConfig(hot_path=hot_path))
    for i in range(40):
        z = TARGET + rng.normal(0.0, 2.0, 3)
        a.process(PositionMeasurement(i / 30, z, R, "camera", origin=np.zeros(3), correlated=L))
        b.process(PositionMeasurement(i / 30, z, R + np.outer(L, L), "camera", origin=np.zeros(3)))
    np.testing.assert_allclose(a.x, b.x, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(a.P, b.P, rtol=1e-12, atol=1e-12)
    assert a.C is None


@pytest.mark.parametrize("motion", ["cv", "imm"])
def test_measurements_without_a_correlated_part_track_as_before(motion):
    """A radar's measurements carry no correlated part: the consider state then changes nothing they see."""
    rng = np.random.default_rng(2)
    on, off = make_filter(KalmanConfig(motion=motion, correlation_time_s=1.0)), make_filter(KalmanConfig(motion=motion))
    for i in range(60):
        z = TARGET + np.array([0.5 * i / 30, 0.0, 0.0]) + rng.normal(0.0, 1.0, 3)
        m = PositionMeasurement(i / 30, z, np.eye(3), "radar")
        assert on.process(m).reason == off.process(m).reason
    np.testing.assert_allclose(on.x, off.x, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(on.P, off.P, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(on.C, 0.0)


@pytest.mark.parametrize("motion", ["cv", "imm"])
def test_radar_fixes_shrink_the_cross_covariance_and_late_frames_replay_exactly(motion):
    _, R, L = _geometry(0.6)
    chol = np.linalg.cholesky(R)
    rng = np.random.default_rng(3)
    ms = []
    for i in range(90):
        t = i / 30
        z = TARGET + chol @ rng.standard_normal(3) + 0.8 * L
        ms.append(PositionMeasurement(t, z, R, "camera", origin=np.zeros(3), correlated=L))
        if i % 3 == 0:
            ms.append(PositionMeasurement(t + 0.01, TARGET + rng.normal(0.0, 0.5, 3), 0.25 * np.eye(3), "radar"))
    cfg = KalmanConfig(motion=motion, correlation_time_s=2.0)
    in_order = make_filter(cfg)
    for m in ms:
        in_order.process(m)
    camera_only = make_filter(cfg)
    for m in ms:
        if m.source == "camera":
            camera_only.process(m)
    # the radar, which does not share the camera's error, pins the position: less of it stays correlated
    assert float(np.linalg.norm(in_order.C[:3])) < 0.5 * float(np.linalg.norm(camera_only.C[:3]))
    late = make_filter(cfg)
    order = list(range(len(ms)))
    for k in range(5, len(order) - 3, 7):  # every seventh measurement arrives three places late
        order[k], order[k + 3] = order[k + 3], order[k]
    for k in order:
        late.process(ms[k])
    np.testing.assert_allclose(late.x, in_order.x, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(late.P, in_order.P, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(late.C, in_order.C, rtol=1e-9, atol=1e-9)


def test_camera_measurement_splits_the_range_variance():
    cam = Pose.from_euler(np.array([1.0, 2.0, 30.0]), 0.0, 0.1, 0.7)
    rae, cov = np.array([55.0, 0.1, -0.05]), np.diag([5.0**2, 1e-6, 1e-6])
    whole = camera_measurement(2.0, rae, cov, cam)
    split = camera_measurement(2.0, rae, cov, cam, range_correlated_share=0.4)
    assert whole.correlated is None
    np.testing.assert_allclose(split.z, whole.z)
    np.testing.assert_allclose(split.R_total, whole.R, rtol=1e-9, atol=1e-9)
    los = (split.z - split.origin) / np.linalg.norm(split.z - split.origin)
    np.testing.assert_allclose(split.correlated, math.sqrt(0.4) * 5.0 * los, rtol=1e-9)
    with pytest.raises(ValueError, match="range_correlated_share"):
        camera_measurement(2.0, rae, cov, cam, range_correlated_share=1.0)


def test_bad_input_is_named():
    with pytest.raises(ValueError, match="PositionMeasurement.correlated"):
        PositionMeasurement(0.0, np.zeros(3), np.eye(3), correlated=[1.0, 2.0])
    with pytest.raises(ValueError, match="PositionMeasurement.correlated"):
        PositionMeasurement(0.0, np.zeros(3), np.eye(3), correlated=[1.0, math.nan, 0.0])
    with pytest.raises(ConfigError, match="hot_path"):
        KalmanConfig(correlation_time_s=1.0, hot_path="filterpy")
    with pytest.raises(ConfigError, match="correlation_time_s"):
        KalmanConfig(correlation_time_s=0.0)
    with pytest.raises(ConfigError, match="range_correlated_share: 0.3 is not allowed with range_calibration"):
        PerceptionConfig(range_calibration=True, range_correlated_share=0.3)


def test_the_first_frames_are_exactly_consistent():
    """Over a few frames of a nearly constant error (τ 20 s, 90 % of the range variance) the CV filter's
    model is exact: the mean NEES is χ²(3)'s mean, 3 (it is ~17 with the cross-covariance's sign flipped)."""
    nees, _ = _monte_carlo("cv", 20.0, share=0.9, tau=20.0, runs=1500, seconds=5 / 30 + 1e-9, seed=7)
    assert 2.6 < nees < 3.4


def _schmidt_reference(cfg: KalmanConfig, ms: list[PositionMeasurement], models: tuple[str, ...]
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[float]]:
    """(x, P, C, each measurement's gate d²) of an independent Schmidt filter: each model's joint state [x; ξ]
    (7) with the textbook (IMM) mixing, prediction and a Joseph-form update whose gain on ξ is zero,
    moment-matched at the end; d² against the moment-matched prediction."""
    tau, first = cfg.correlation_time_s, ms[0]
    Pa = np.zeros((7, 7))
    Pa[:3, :3] = first.R_total
    Pa[3:6, 3:6] = cfg.init_speed_std**2 * np.eye(3)
    Pa[6, 6] = 1.0
    if first.source == "camera":
        Pa[:3, 6] = Pa[6, :3] = -first.correlated  # x − z = −(L ξ + w)
    xs = [np.concatenate([first.z, np.zeros(4)]) for _ in models]
    Ps = [Pa.copy() for _ in models]
    mu = np.array([1.0 - cfg.initial_hover_probability, cfg.initial_hover_probability])[: len(models)]
    mu = mu / mu.sum()
    t, d2s = first.t, []
    for m in ms[1:]:
        dt, t = m.t - t, m.t
        phi = math.exp(-dt / tau)
        if len(models) == 2:  # mixing
            M = transition_matrix(dt, cfg.mean_move_s, cfg.mean_hover_s)
            cbar = mu @ M
            mixed = []
            for j in range(2):
                w = M[:, j] * mu / cbar[j]
                x0 = sum(w[i] * xs[i] for i in range(2))
                mixed.append((x0, sum(w[i] * (Ps[i] + np.outer(xs[i] - x0, xs[i] - x0)) for i in range(2))))
        else:
            cbar, mixed = np.ones(1), [(xs[0], Ps[0])]
        L = m.correlated if m.source == "camera" else np.zeros(3)
        Ha = np.hstack([np.eye(3), np.zeros((3, 3)), L[:, None]])
        likes, predicted = [], []
        for j, model in enumerate(models):
            F, Q = np.eye(7), np.zeros((7, 7))
            F[6, 6], Q[6, 6] = phi, 1.0 - phi * phi
            if model == "cv":
                F[:3, 3:6] = dt * np.eye(3)
                Q[:6, :6] = process_noise(dt, cfg.accel_std)
            else:
                F[3:6, 3:6] = 0.0
                Q[:6, :6] = np.diag([cfg.hover_position_std**2 * dt] * 3 + [cfg.hover_speed_std**2] * 3)
            x, P = F @ mixed[j][0], F @ mixed[j][1] @ F.T + Q
            predicted.append((x, P))
            S = Ha @ P @ Ha.T + m.R
            K = np.zeros((7, 3))
            K[:6] = (P @ Ha.T @ np.linalg.inv(S))[:6]  # ξ is considered: no gain on it
            y = m.z - Ha @ x
            A = np.eye(7) - K @ Ha
            xs[j], Ps[j] = x + K @ y, A @ P @ A.T + K @ m.R @ K.T
            likes.append(math.exp(-0.5 * float(y @ np.linalg.solve(S, y))) / math.sqrt(np.linalg.det(S)))
        xc = sum(cbar[j] * predicted[j][0] for j in range(len(models)))
        Pc = sum(cbar[j] * (predicted[j][1] + np.outer(predicted[j][0] - xc, predicted[j][0] - xc))
                 for j in range(len(models)))
        yc = m.z - Ha @ xc
        d2s.append(float(yc @ np.linalg.solve(Ha @ Pc @ Ha.T + m.R, yc)))
        mu = cbar * np.array(likes)
        mu = mu / mu.sum()
    x = sum(mu[j] * xs[j] for j in range(len(models)))
    P = sum(mu[j] * (Ps[j] + np.outer(xs[j] - x, xs[j] - x)) for j in range(len(models)))
    return x[:6], P[:6, :6], P[:6, 6], d2s


@pytest.mark.parametrize("motion", ["cv", "imm"])
def test_the_filter_is_the_textbook_schmidt_filter(motion):
    """Random time steps, radar and camera measurements (each with its own correlated part): x, P and C equal
    an independent joint-state Schmidt filter (and, for the IMM, the textbook mixing of the joint states)."""
    cfg = KalmanConfig(motion=motion, correlation_time_s=1.5, clamp_speed=False, min_mode_probability=1e-12,
                       gate_probability=1 - 1e-12, max_speed=1e3, max_accel=1e4)
    rng = np.random.default_rng(5)
    _, R, L = _geometry(0.6)
    chol = np.linalg.cholesky(R)
    ms, t = [], 0.0
    for k in range(80):
        t += float(rng.uniform(0.01, 0.12))
        truth = TARGET + np.array([3.0 * min(t, 3.0), 0.0, 0.0])
        if k % 4 == 3:
            ms.append(PositionMeasurement(t, truth + rng.normal(0.0, 0.7, 3), 0.5 * np.eye(3), "radar"))
        else:
            ms.append(PositionMeasurement(t, truth + chol @ rng.standard_normal(3) + 0.5 * L, R, "camera",
                                          origin=np.zeros(3),
                                          correlated=L * float(rng.uniform(0.5, 1.5))))
    x, P, C, d2s = _schmidt_reference(cfg, ms, ("cv",) if motion == "cv" else ("cv", "hover"))
    kf = make_filter(cfg)
    for k, m in enumerate(ms):
        if k:
            assert kf.assess(m)[1] == pytest.approx(d2s[k - 1], rel=1e-8)  # the gate sees the same S
        assert kf.process(m).accepted
    np.testing.assert_allclose(kf.x, x, rtol=1e-8, atol=1e-9)
    np.testing.assert_allclose(kf.P, P, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(kf.C, C, rtol=1e-8, atol=1e-10)


@pytest.mark.parametrize("motion", ["cv", "imm"])
def test_another_sensors_correlated_part_is_taken_as_white(motion):
    """A teammate's (or the ground camera's) correlated part is its own sensor's score, not this track's ξ."""
    _, R, L = _geometry(0.6)
    rng = np.random.default_rng(4)
    cfg = KalmanConfig(motion=motion, correlation_time_s=1.5)
    chol, chol_total = np.linalg.cholesky(R), np.linalg.cholesky(R + np.outer(L, L))
    a, b = make_filter(cfg), make_filter(cfg)
    fused = 0
    for i in range(30):
        own = PositionMeasurement(i / 30, TARGET + chol @ rng.standard_normal(3) + 0.5 * L, R, "camera",
                                  origin=np.zeros(3), correlated=L)
        z = TARGET + chol_total @ rng.standard_normal(3)
        a.process(own)
        b.process(own)
        fused += a.process(PositionMeasurement(i / 30 + 0.01, z, R, "teammate", origin=np.ones(3),
                                               correlated=L)).accepted
        b.process(PositionMeasurement(i / 30 + 0.01, z, R + np.outer(L, L), "teammate", origin=np.ones(3)))
    assert fused > 10
    np.testing.assert_allclose(a.x, b.x, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(a.P, b.P, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(a.C, b.C, rtol=1e-12, atol=1e-12)
