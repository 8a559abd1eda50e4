"""Data-level radar: detection probability, false alarms, coverage, covariance, schedule."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cuav_env.sensors.radar import Radar, RadarConfig
from perception.validation import ConfigError


def _at(radar: Radar, rng_m: float, az_deg: float = 0.0, el_deg: float = 0.0) -> np.ndarray:
    """World point at (range, azimuth, elevation) in the radar frame."""
    az, el = math.radians(az_deg), math.radians(el_deg)
    local = rng_m * np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    return radar.pose.apply(local)


def _pd(radar: Radar, pos: np.ndarray, rcs: float, scans: int = 2000) -> float:
    hits = 0
    for k in range(scans):
        hits += any(d.truth_id == 7 for d in radar.scan(k * 0.2, [(7, pos, rcs)]))
    return hits / scans


@pytest.mark.parametrize("model", ["constant", "swerling1"])
def test_empirical_detection_probability(model: str) -> None:
    cfg = RadarConfig(detection_model=model, detection_probability=0.9, has_false_alarms=False)
    radar = Radar(cfg, np.random.default_rng(0))
    pos = _at(radar, cfg.reference_range, 10.0, 5.0)
    assert abs(_pd(radar, pos, cfg.reference_rcs) - 0.9) <= 0.03


def test_swerling_pd_scales_with_range_and_rcs() -> None:
    cfg = RadarConfig(has_false_alarms=False)
    radar = Radar(cfg, np.random.default_rng(1))
    pd_ref, snr_ref = radar.detection_probability(cfg.reference_range, cfg.reference_rcs)
    assert pd_ref == pytest.approx(0.9)
    pd2, snr2 = radar.detection_probability(2 * cfg.reference_range, cfg.reference_rcs)
    assert snr2 == pytest.approx(snr_ref / 16)  # R^-4
    assert pd2 == pytest.approx(cfg.false_alarm_rate ** (1 / (1 + snr2)))
    assert radar.detection_probability(cfg.reference_range, 4 * cfg.reference_rcs)[1] == pytest.approx(
        4 * snr_ref
    )
    assert (
        abs(_pd(radar, _at(radar, 1800.0), cfg.reference_rcs) - radar.detection_probability(1800.0, 0.1)[0])
        < 0.03
    )


def test_false_alarm_rate_matches_the_poisson_mean() -> None:
    cfg = RadarConfig(false_alarm_rate=2e-5)
    radar = Radar(cfg, np.random.default_rng(2))
    lam = radar.expected_false_alarms_per_scan
    n_cells = (cfg.range_limits[1] - cfg.range_limits[0]) / cfg.range_resolution * 60 * 8
    assert lam == pytest.approx(2e-5 * n_cells)
    counts = []
    for k in range(2000):
        dets = radar.scan(k * 0.2, [])
        assert all(d.is_false_alarm for d in dets)
        assert all(radar.in_coverage(d.position_world) for d in dets)
        counts.append(len(dets))
    counts = np.array(counts)
    assert abs(counts.mean() - lam) < 4 * math.sqrt(lam / 2000)
    assert counts.var() == pytest.approx(lam, rel=0.15)  # Poisson: variance = mean
    assert (
        Radar(cfg.replace(has_false_alarms=False), np.random.default_rng(0)).expected_false_alarms_per_scan
        == 0
    )


def test_out_of_coverage_never_detected() -> None:
    cfg = RadarConfig.preset("perfect")
    radar = Radar(cfg, np.random.default_rng(3))
    half_az, half_el = cfg.field_of_view_deg[0] / 2, cfg.field_of_view_deg[1] / 2
    outside = [
        _at(radar, 500.0, half_az + 0.5),
        _at(radar, 500.0, -half_az - 0.5),
        _at(radar, 500.0, 0, half_el + 0.5),
        _at(radar, 500.0, 0, -half_el - 0.5),
        _at(radar, cfg.range_limits[1] + 1.0),
        _at(radar, cfg.range_limits[0] - 1.0),
        _at(radar, 500.0, 180.0),
    ]
    inside = _at(radar, 500.0, half_az - 0.5, half_el - 0.5)
    targets = [(i, p, 1.0) for i, p in enumerate(outside)] + [(99, inside, 1.0)]
    for k in range(200):
        dets = radar.scan(k * 0.2, targets)
        assert [d.truth_id for d in dets] == [99]
    d = dets[0]
    np.testing.assert_allclose(d.position_world, inside, atol=1e-9)  # perfect: exact
    assert d.range == pytest.approx(500.0)
    assert math.degrees(d.azimuth) == pytest.approx(half_az - 0.5)


def test_covariance_consistent_with_noise() -> None:
    cfg = RadarConfig(
        detection_model="constant",
        detection_probability=1.0,
        has_false_alarms=False,
        range_noise_std=3.0,
        azimuth_noise_std_deg=0.3,
        elevation_noise_std_deg=0.6,
    )
    radar = Radar(cfg, np.random.default_rng(4))
    truth = _at(radar, 400.0, 20.0, -5.0)
    sph_err, nees = [], []
    for k in range(2000):
        (d,) = radar.scan(k * 0.2, [(1, truth, 0.1)])
        rel = radar.pose.apply_inverse(truth)
        r = np.linalg.norm(rel)
        sph_err.append(
            [d.range - r, d.azimuth - math.atan2(rel[1], rel[0]), d.elevation - math.asin(rel[2] / r)]
        )
        e = d.position_world - truth
        nees.append(float(e @ np.linalg.solve(d.covariance_world, e)))
        m = d.to_measurement()
        assert m.source == "radar" and m.truth_id == 1
    std = np.std(np.array(sph_err), axis=0)
    np.testing.assert_allclose(std, [3.0, math.radians(0.3), math.radians(0.6)], rtol=0.06)
    assert np.mean(nees) == pytest.approx(3.0, rel=0.08)  # χ²(3) mean
    np.testing.assert_allclose(
        np.diag(d.covariance_spherical), [9.0, math.radians(0.6) ** 2, math.radians(0.3) ** 2]
    )
    np.testing.assert_allclose(d.spherical, [d.range, math.pi / 2 - d.elevation, d.azimuth])
    np.testing.assert_allclose(d.to_measurement().z, d.position_world)


def test_schedule_and_determinism() -> None:
    radar = Radar(RadarConfig(), np.random.default_rng(5))
    assert radar.due(0.0)
    radar.scan(0.0, [])
    assert not radar.due(0.1) and radar.due(0.2)
    radar.scan(0.21, [])
    assert not radar.due(0.39) and radar.due(0.4)
    radar.reset()
    assert radar.due(0.0)
    tgt = [(1, np.array([600.0, 50.0, 150.0]), 0.05)]
    runs = []
    for _ in range(2):
        r = Radar(RadarConfig(false_alarm_rate=1e-5), np.random.default_rng(42))
        runs.append([(d.truth_id, d.range, d.azimuth) for k in range(20) for d in r.scan(k * 0.2, tgt)])
    assert runs[0] == runs[1] and len(runs[0]) > 20


def test_no_elevation_measurement() -> None:
    cfg = RadarConfig(
        has_elevation=False, detection_model="constant", detection_probability=1.0, has_false_alarms=False
    )
    radar = Radar(cfg, np.random.default_rng(6))
    (d,) = radar.scan(0.0, [(1, _at(radar, 300.0, 0.0, 10.0), 0.1)])
    assert d.elevation == 0.0
    assert d.covariance_spherical[1, 1] == pytest.approx(math.radians(40.0) ** 2 / 12)


def test_bad_config_and_inputs() -> None:
    with pytest.raises(ConfigError, match="range_limits"):
        RadarConfig(range_limits=(100.0, 50.0))
    with pytest.raises(ConfigError, match="field_of_view_deg"):
        RadarConfig.from_dict({"field_of_view_deg": [120.0]})
    with pytest.raises(ConfigError, match="detection_probability"):
        RadarConfig(detection_probability=1.0)
    with pytest.raises(ConfigError, match="detection_model"):
        RadarConfig.from_dict({"detection_model": "swerling9"})
    with pytest.raises(ConfigError, match="update_rte"):
        RadarConfig.from_dict({"update_rte": 5})
    with pytest.raises(ValueError, match="rng"):
        Radar(RadarConfig(), 42)  # type: ignore[arg-type]
    radar = Radar(RadarConfig(), np.random.default_rng(0))
    with pytest.raises(ValueError, match=r"targets\[0\]"):
        radar.scan(0.0, [(1, np.zeros(3))])  # type: ignore[list-item]
    with pytest.raises(ValueError, match="rcs_m2"):
        radar.scan(0.0, [(1, np.ones(3) * 100, -1.0)])
    assert RadarConfig.preset("default") == RadarConfig()


def test_radar_feeds_the_tracker() -> None:
    from perception.tracking import TrackManager

    radar = Radar(RadarConfig(false_alarm_rate=1e-5), np.random.default_rng(7))  # ~2 false alarms per scan
    tm = TrackManager()

    def truth(t: float) -> np.ndarray:
        return np.array([700.0 - 8.0 * t, 100.0 + 3.0 * t, 120.0])

    for k in range(100):  # 20 s at 5 Hz
        t = k / radar.config.update_rate
        assert radar.due(t)
        dets = radar.scan(t, [(1, truth(t), 0.1)])
        tm.step(t, [d.to_measurement() for d in dets], in_coverage=radar.in_coverage)
    conf = tm.confirmed_tracks()
    assert len(conf) == 1 and conf[0].majority_truth_id == 1
    assert np.linalg.norm(conf[0].position - truth(conf[0].t)) < 5.0
    np.testing.assert_allclose(conf[0].velocity, [-8.0, 3.0, 0.0], atol=1.5)


def test_the_default_radar_sees_every_scenarios_start_area() -> None:
    """At the origin (under the observer) its beam passed below the targets: the cue never came."""
    from cuav_env.scenarios.presets import SCENARIOS, sample_start

    radar = Radar(RadarConfig(), np.random.default_rng(0))
    rng = np.random.default_rng(1)
    for name, preset in SCENARIOS.items():
        starts = [sample_start(preset, rng, 30.0)[2] for _ in range(200)]
        assert all(radar.in_coverage(p) for p in starts), name
