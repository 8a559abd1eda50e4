"""The own position's reported error: the filter's covariance plus the GNSS bias that no fix reveals, and the
world covariance of a target belief that adds it."""

from __future__ import annotations

import numpy as np
import pytest

from perception.pipeline import NavSample, PerceptionConfig
from perception.pipeline.config import NavigationNoise
from perception.pipeline.own_state import OwnPosition
from perception.pipeline.records import TargetEstimate
from perception.validation import ConfigError


def test_the_gnss_bias_model_moves_as_the_simulated_receivers():
    walk = NavigationNoise(gnss_bias_walk_horizontal=0.1, gnss_bias_walk_vertical=0.2, gnss_bias_std_horizontal=0.3)
    phi, q = walk.gnss_bias_step(25.0)
    assert phi == pytest.approx([1.0, 1.0, 1.0]) and q == pytest.approx([0.25, 0.25, 1.0])  # walk²·dt
    assert np.diag(walk.gnss_bias_cov0) == pytest.approx([0.09, 0.09, 0.0])
    assert np.diag(walk.gnss_white_cov) == pytest.approx([1.5**2 - 0.09, 1.5**2 - 0.09, 9.0])  # the rest is bias
    steady = walk.replace(gnss_bias_model="gauss_markov", gnss_bias_time_constant_s=10.0)
    phi, q = steady.gnss_bias_step(10.0)
    gm = 0.09 * (1 - np.exp(-2))
    assert phi == pytest.approx([np.exp(-1)] * 3) and q == pytest.approx([gm, gm, 0.0])
    none = walk.replace(gnss_bias_model="none")
    assert not none.gnss_bias_step(5.0)[1].any() and not none.gnss_bias_cov0.any()
    assert not NavigationNoise.preset("ideal").gnss_bias_step(50.0)[1].any()
    with pytest.raises(ConfigError, match="gnss_bias_model"):
        NavigationNoise(gnss_bias_model="drift")
    with pytest.raises(ConfigError, match=r"gnss_bias_std_horizontal: 3.0 is not allowed; expected <= horizontal_std"):
        NavigationNoise(horizontal_std=1.0, gnss_bias_std_horizontal=3.0)
    with pytest.raises(ConfigError, match="gnss_bias_std_vertical"):
        NavigationNoise(gnss_bias_std_vertical=3.5)


def _fly(own: OwnPosition, rng: np.random.Generator, seconds: float, walk: np.ndarray, white: np.ndarray
         ) -> np.ndarray:
    """A hovering observer at the origin, GNSS fixes at 5 Hz with a random-walk bias, velocity aiding;
    returns the own-position error at the end."""
    bias = np.zeros(3)
    for k in range(int(seconds * 5)):
        t = 0.2 * k
        if k:
            bias = bias + rng.standard_normal(3) * walk * np.sqrt(0.2)
        own.add_fix(t, bias + rng.standard_normal(3) * white)
        own.add_velocity(t, rng.standard_normal(3) * 0.1, np.eye(3) * 0.01)
    return own.state(0.2 * (int(seconds * 5) - 1))[0]


@pytest.mark.parametrize("seconds", [10.0, 40.0])
def test_the_reported_own_position_error_covers_the_bias_walk_the_filter_cannot_see(seconds):
    nav = NavigationNoise()  # consumer: white 1.5 / 3 m, bias walk 0.05 / 0.1 m/√s
    walk = np.array([nav.gnss_bias_walk_horizontal] * 2 + [nav.gnss_bias_walk_vertical])
    white = np.array([nav.horizontal_std] * 2 + [nav.vertical_std])
    rng = np.random.default_rng(0)
    filt, common = [], []
    for _ in range(400):
        own = OwnPosition(nav, accel_std=3.0)
        e = _fly(own, rng, seconds, walk, white)
        t = own.filter.t
        filt.append(e @ np.linalg.solve(own.state(t)[2], e))
        common.append(e @ np.linalg.solve(own.common_cov(t), e))
    # consistent: χ²(3), mean 3 (over seeds the mean of 400 draws spreads by about ±0.2); the filter alone thinks
    # it knows its position better than it does, the more so the longer the bias has walked
    assert np.mean(common) == pytest.approx(3.0, rel=0.15)
    if seconds > 10:
        assert np.mean(filt) > 1.5 * np.mean(common)


def test_without_fixes_the_own_position_is_the_latest_sample_with_one_fixs_error():
    nav = NavigationNoise()
    own = OwnPosition(nav, accel_std=3.0, use_filter=False)
    assert own.state(0.0) is None and own.common_cov(0.0) is None
    own.add_fix(0.0, np.array([5.0, 0.0, 0.0]))  # ignored without the filter
    own.note_nav(NavSample(1.0, np.array([1.0, 2.0, 3.0]), 0.0, 0.0, 0.0))
    pos, vel, P = own.state(1.0)
    assert pos == pytest.approx([1.0, 2.0, 3.0]) and not vel.any()
    assert own.common_cov(1.0) == pytest.approx(nav.position_cov)  # the first sample: no bias has walked yet
    own.note_nav(NavSample(26.0, np.array([1.0, 2.0, 3.0]), 0.0, 0.0, 0.0))
    walked = np.diag([0.05**2 * 25, 0.05**2 * 25, 0.1**2 * 25])  # the consumer bias's walk over 25 s
    assert own.common_cov(26.0) == pytest.approx(nav.position_cov + walked)


def test_the_world_covariance_adds_the_own_error_to_the_position_block_only():
    P = np.diag([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    est = TargetEstimate(0.0, 1, np.zeros(3), np.zeros(3), P, "camera", True, True, None, 0.5, None,
                         np.full((3, 3), 0.5))
    W = est.world_covariance
    assert W[:3, :3] == pytest.approx(P[:3, :3] + 0.5) and W[3:, 3:] == pytest.approx(P[3:, 3:])
    assert W[:3, 3:] == pytest.approx(0.0) and est.covariance[0, 0] == 1.0  # the filter's is left as it is
    bare = TargetEstimate(0.0, 1, np.zeros(3), np.zeros(3), P, "camera", True, True, None, 0.5, None)
    assert bare.world_covariance is P


def test_the_pipeline_adds_its_own_error_to_the_camera_fed_tracks_only():
    from perception.pipeline import Perception
    from tests.perception.test_pipeline import DT, INTR, MOUNT, OBSERVER, _frame, _nav, _radar

    rng = np.random.default_rng(4)
    radar_only = Perception(PerceptionConfig(use_camera=False))
    fused = Perception(PerceptionConfig())
    for k in range(121):  # 4 s: fixes and frames at 30 Hz, a radar plot every 0.2 s
        t = k * DT
        radar = _radar(rng, t) if k % 6 == 0 else None
        dets, nav = _frame(rng, t, clutter=False), _nav(rng, t)
        for p in (radar_only, fused):
            p.add_fix(t, OBSERVER)
            p.update(t, dets, nav, INTR, MOUNT, radar=radar)
    t = 120 * DT
    est = fused.estimate(t)
    assert est is not None and est.source == "fused"
    own_P = fused.own_state(t)[2]  # what the own filter believes; 4 s of bias walk add to it
    assert np.linalg.eigvalsh(est.own_position_cov - own_P).min() > -1e-9
    assert est.own_position_cov[2, 2] > own_P[2, 2] + 0.5 * 0.1**2 * 4.0
    assert est.world_covariance[:3, :3] == pytest.approx(est.covariance[:3, :3] + est.own_position_cov)
    # the radar's plots are not placed through the own estimate: its track carries none of that error
    cue = radar_only.estimate(t)
    assert cue is not None and cue.source == "radar" and cue.own_position_cov is None
    assert cue.world_covariance is cue.covariance
