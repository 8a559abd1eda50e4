"""Observer GNSS + attitude: presets, noise statistics, rate, latency, biases, interpolation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cuav_env.sensors.gnss_imu import NavigationConfig, NavigationSensors, NavReading, interpolate_nav
from perception.geometry import GeodeticOrigin, euler_to_quat, geodetic_to_enu, quat_to_euler, wrap_angle
from perception.validation import ConfigError

PHYS = 1 / 240


def _truth(t: float) -> tuple[np.ndarray, np.ndarray, tuple[float, float, float]]:
    pos = np.array([5.0 * t, -2.0 * t + 0.1 * t * t, 20.0 + math.sin(t)])
    eul = (0.05 * math.sin(2 * t), -0.08 + 0.1 * math.sin(0.1 * t), wrap_angle(0.3 * t - 1.0))
    return pos, euler_to_quat(*eul), eul


def _run(nav: NavigationSensors, seconds: float, rate: float = 240.0):
    """Update at ``rate`` and collect (t, reading) with the truth at each call."""
    out = []
    for k in range(int(round(seconds * rate)) + 1):
        t = k / rate
        pos, q, _ = _truth(t)
        nav.update(t, pos, q)
        out.append((t, nav.latest(t)))
    return out


def test_presets_match_the_issue() -> None:
    c = NavigationConfig.preset("consumer")
    assert (c.gnss.rate_hz, c.gnss.horizontal_std, c.gnss.vertical_std, c.gnss.bias_model) == (
        5.0,
        1.5,
        3.0,
        "random_walk",
    )
    a = c.attitude
    assert (a.rate_hz, a.roll_std_deg, a.pitch_std_deg, a.yaw_std_deg, a.yaw_bias_std_deg) == (
        50.0,
        0.5,
        0.5,
        1.5,
        0.5,
    )
    assert c.gnss.latency_s == a.latency_s == 0.02
    assert NavigationConfig() == c  # consumer is the default
    rtk = NavigationConfig.preset("rtk")
    assert rtk.gnss.horizontal_std <= 0.02 and rtk.gnss.vertical_std <= 0.03
    with pytest.raises(ConfigError, match="gnss.bias_model"):
        NavigationConfig.from_dict({"preset": "consumer", "gnss": {"bias_model": "drift"}})
    with pytest.raises(ConfigError, match="preset"):
        NavigationConfig.preset("military")


def test_ideal_equals_truth() -> None:
    origin = GeodeticOrigin(lat_deg=-33.9, lon_deg=151.2, alt_m=30.0)
    nav = NavigationSensors(NavigationConfig.preset("ideal"), np.random.default_rng(0), origin)
    for t, r in _run(nav, 3.0):
        pos, q, eul = _truth(t)
        assert r is not None and r.t_stamp == t and r.t_attitude == t
        np.testing.assert_allclose(r.position_world_estimate, pos, atol=1e-9)
        np.testing.assert_allclose(geodetic_to_enu(r.lat, r.lon, r.alt, origin), pos, atol=1e-6)
        np.testing.assert_allclose(
            (r.roll, r.pitch, wrap_angle(r.yaw - eul[2])), (eul[0], eul[1], 0.0), atol=1e-9
        )
        assert abs(abs(float(r.quaternion @ q)) - 1) < 1e-12


def test_consumer_noise_statistics() -> None:
    nav = NavigationSensors(NavigationConfig.preset("consumer"), np.random.default_rng(1))
    gnss_err, att_err, seen_g, seen_a = [], [], set(), set()
    for k in range(200 * 50 + 1):  # 200 s at 50 Hz calls
        t = k / 50
        pos, q, eul = _truth(t)
        nav.update(t, pos, q)
        f, a = nav._fixes[-1], nav._atts[-1]
        if f.t == t and t not in seen_g:
            seen_g.add(t)
            gnss_err.append(f.position - pos - nav.gnss_bias)
        if a.t == t and t not in seen_a:
            seen_a.add(t)
            att_err.append([a.roll - eul[0], a.pitch - eul[1], wrap_angle(a.yaw - eul[2])])
    g = np.array(gnss_err)
    assert len(g) == 1001
    np.testing.assert_allclose(g.std(axis=0), [1.5, 1.5, 3.0], rtol=0.08)
    np.testing.assert_allclose(g.mean(axis=0), 0.0, atol=0.3)
    a = np.degrees(np.array(att_err))
    np.testing.assert_allclose(a.std(axis=0), [0.5, 0.5, 1.5], rtol=0.05)
    np.testing.assert_allclose(a.mean(axis=0), np.degrees(nav.attitude_bias), atol=0.05)  # constant yaw bias
    assert nav.attitude_bias[0] == nav.attitude_bias[1] == 0.0
    assert 0 < np.linalg.norm(nav.gnss_bias) < 10  # a slow random walk


def test_rate_and_latency() -> None:
    cfg = NavigationConfig.preset("consumer")
    nav = NavigationSensors(cfg, np.random.default_rng(2))
    fix_stamps, att_stamps = set(), set()
    for t, r in _run(nav, 2.0):
        assert r is not None
        fix_stamps.add(r.t_stamp)
        att_stamps.add(r.t_attitude)
        if t >= 0.1:  # after the first reading, nothing is seen before its latency has passed
            assert (
                r.t_stamp <= t - cfg.gnss.latency_s + 1e-9
                and r.t_attitude <= t - cfg.attitude.latency_s + 1e-9
            )
            # ... and the newest available one is seen (sample-and-hold at the stream's rate)
            assert t - cfg.gnss.latency_s - r.t_stamp < 1 / cfg.gnss.rate_hz + PHYS
            assert t - cfg.attitude.latency_s - r.t_attitude < 1 / cfg.attitude.rate_hz + PHYS
    assert np.allclose(np.diff(sorted(fix_stamps)), 0.2, atol=PHYS)
    assert np.allclose(np.diff(sorted(att_stamps)), 0.02, atol=PHYS)
    assert len(fix_stamps) == 10 and len(att_stamps) in (99, 100)  # the newest ones are not out yet


def test_first_reading_available_at_once_and_time_must_not_go_back() -> None:
    nav = NavigationSensors(NavigationConfig.preset("consumer"), np.random.default_rng(3))
    assert nav.latest(0.0) is None
    pos, q, _ = _truth(0.0)
    nav.update(0.0, pos, q)
    assert isinstance(nav.latest(0.0), NavReading)
    with pytest.raises(ValueError, match="t:"):
        nav.update(-1.0, pos, q)
    with pytest.raises(ValueError, match="true_position_world"):
        nav.update(1.0, np.zeros(2), q)
    with pytest.raises(ValueError, match="rng"):
        nav.reset(7)  # type: ignore[arg-type]
    nav.reset()
    assert nav.latest(10.0) is None


def test_yaw_bias_constant_in_episode_and_different_across_seeds() -> None:
    cfg = NavigationConfig.preset("consumer")
    nav = NavigationSensors(cfg, np.random.default_rng(4))
    b0 = nav.attitude_bias
    _run(nav, 1.0)
    np.testing.assert_array_equal(nav.attitude_bias, b0)
    biases = [NavigationSensors(cfg, np.random.default_rng(s)).attitude_bias[2] for s in range(300)]
    assert len(set(biases)) == 300
    assert math.degrees(float(np.std(biases))) == pytest.approx(0.5, rel=0.12)
    nav.reset(np.random.default_rng(5))
    assert nav.attitude_bias[2] != b0[2]


def test_determinism_with_the_same_seed() -> None:
    def record(seed: int) -> list[tuple]:
        nav = NavigationSensors(NavigationConfig.preset("consumer"), np.random.default_rng(seed))
        return [(r.t_stamp, r.lat, r.lon, r.alt, r.roll, r.pitch, r.yaw) for _, r in _run(nav, 1.0, rate=60)]

    assert record(11) == record(11)
    assert record(11) != record(12)


def test_interpolation_time_aligns() -> None:
    ideal = NavigationConfig.preset("ideal")
    cfg = NavigationConfig(
        gnss=ideal.gnss.replace(rate_hz=5.0, latency_s=0.05),
        attitude=ideal.attitude.replace(rate_hz=50.0, latency_s=0.05),
    )
    nav = NavigationSensors(cfg, np.random.default_rng(6))
    for k in range(int(2.0 * 240) + 1):
        t = k / 240
        pos = np.array([5.0 * t, -2.0 * t, 20.0])  # linear motion: interpolation is exact
        nav.update(t, pos, euler_to_quat(0.0, 0.0, 0.3 * t))
    t_query = 1.53
    r = nav.interpolated(t_query, t_now=2.0)
    np.testing.assert_allclose(r.position_world_estimate, [5.0 * t_query, -2.0 * t_query, 20.0], atol=1e-9)
    assert r.t_stamp == pytest.approx(t_query) and r.t_attitude == pytest.approx(t_query)
    assert quat_to_euler(r.quaternion)[2] == pytest.approx(0.3 * t_query, abs=1e-9)
    assert r.yaw == pytest.approx(0.3 * t_query, abs=1e-9)
    # beyond the newest available reading: held, or extrapolated on request
    held = nav.interpolated(2.0)
    assert held.t_stamp == pytest.approx(1.8)
    ext = nav.interpolated(2.0, extrapolate=True)
    np.testing.assert_allclose(ext.position_world_estimate, [10.0, -4.0, 20.0], atol=1e-9)
    assert ext.yaw == pytest.approx(0.6, abs=1e-9)
    mid = interpolate_nav(nav.interpolated(1.0, 2.0), nav.interpolated(1.2, 2.0), 1.1)
    assert mid.position_world_estimate[0] == pytest.approx(5.5)
