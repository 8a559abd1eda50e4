"""SensorEstimator (perception="classical") inside PursuitEnv: estimate quality, layout, checkers, determinism."""

from __future__ import annotations

import dataclasses
import math
import time
import warnings

import numpy as np
import pytest

from cuav_env.config import EnvConfig
from cuav_env.envs.pursuit import PursuitEnv
from cuav_env.envs.spaces import OBS_NAMES, unscale_observation
from cuav_env.estimation import OracleEstimator
from cuav_env.estimators import make_estimator
from cuav_env.sensing import SensorEstimator
from cuav_env.sensors.detector import DetectorConfig
from cuav_env.sensors.gnss_imu import NavigationConfig
from cuav_env.sensors.radar import RadarConfig
from perception.geometry import Pose

HOVER = {"observer_start": (0.0, 0.0, 30.0, 0.0), "target_start": (35.0, 4.0, 32.0, 0.4)}
ZERO = np.zeros(4, dtype=np.float32)


def _run(env: PursuitEnv, steps: int, options: dict | None = None, seed: int = 0) -> tuple[np.ndarray, dict]:
    obs, info = env.reset(seed=seed, options=options)
    for _ in range(steps):
        obs, _, _, _, info = env.step(ZERO)
    return obs, info


def test_classical_estimate_is_bounded_and_fills_the_oracle_layout():
    env = PursuitEnv(scenario="hover", perception="classical")
    assert isinstance(env.estimator, SensorEstimator)
    obs, info = _run(env, 90, HOVER)  # 3 s
    est, truth = info["estimate"], info["truth"]
    assert est["has_track"] and est["in_view"] and est["box"] is not None
    assert est["source"] in ("camera", "fused")
    rel_true = np.subtract(truth["target_position"], truth["observer_position"])
    err = np.linalg.norm(np.subtract(est["position"], truth["target_position"]))
    assert err < 0.35 * np.linalg.norm(rel_true)  # classical range with an assumed 0.5 m width
    phys = unscale_observation(obs)
    rel_est = np.array([phys["target_pos_fwd"], phys["target_pos_left"], phys["target_pos_up"]])
    bearing = math.degrees(math.atan2(rel_est[1], rel_est[0]) - math.atan2(rel_true[1], rel_true[0]))
    assert abs(bearing) < 2.0 and abs(rel_est[2] - rel_true[2]) < 1.0
    assert phys["target_has_track"] == 1.0 and phys["target_in_view"] == 1.0
    assert phys["target_payload_prob"] == pytest.approx(0.5)  # no classifier yet
    assert min(phys[f"target_pos_std_{a}"] for a in ("fwd", "left", "up")) > 0  # honest, non-zero σ
    k = env.unwrapped.camera.intrinsics
    assert 0 < est["distance"] < 200 and abs(est["azimuth_deg"]) < math.degrees(k.hfov) / 2
    oracle = PursuitEnv(scenario="hover")
    o_obs, o_info = _run(oracle, 5, HOVER)
    assert obs.shape == o_obs.shape and obs.dtype == o_obs.dtype and env.obs_fields == OBS_NAMES
    assert set(info["estimate"]) == set(o_info["estimate"]) and set(info) == set(o_info)
    assert env.observation_space.contains(obs)
    env.close()
    oracle.close()


def test_radar_cue_when_the_target_is_not_in_view():
    env = PursuitEnv(perception="classical")  # default ground radar 150 m west, boresight east
    _, info = _run(env, 45, {"observer_start": (0.0, 0.0, 30.0, math.pi), "target_start": (150.0, 0.0, 40.0, 0.0)})
    est = info["estimate"]
    assert not info["truth"]["in_view"] and est["has_track"] and not est["in_view"] and est["source"] == "radar"
    assert np.linalg.norm(np.subtract(est["position"], info["truth"]["target_position"])) < 10.0
    env.close()
    env = PursuitEnv(perception="classical", radar=None)
    _, info = _run(env, 45, {"observer_start": (0.0, 0.0, 30.0, math.pi), "target_start": (150.0, 0.0, 40.0, 0.0)})
    assert not info["estimate"]["has_track"] and info["estimate"]["source"] == "none"
    env.close()


def test_env_checkers_pass_with_classical_perception():
    from gymnasium.utils.env_checker import check_env as gym_check
    from stable_baselines3.common.env_checker import check_env as sb3_check

    env = PursuitEnv(perception="classical")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        gym_check(env, skip_render_check=True)
        sb3_check(env, warn=True)
    env.close()
    assert [str(w.message) for w in caught] == []


def test_classical_mode_is_deterministic_per_seed():
    def rollout(env: PursuitEnv, seed: int) -> np.ndarray:
        rng = np.random.default_rng(5)
        out = [env.reset(seed=seed)[0]]
        for _ in range(60):
            out.append(env.step(rng.uniform(-0.3, 0.3, 4).astype(np.float32))[0])
        return np.array(out)

    env = PursuitEnv(perception="classical")
    a = rollout(env, 3)
    rollout(env, 4)
    b = rollout(env, 3)
    env.close()
    assert np.array_equal(a, b)


def test_encoder_mount_reproduces_the_camera_pose():
    env = PursuitEnv(perception="classical", camera={"mount": "gimbal", "tilt_deg": -12.0})
    env.reset(seed=0, options=HOVER)
    for _ in range(20):
        env.step(np.array([0.6, 0.3, 0.0, 0.5], dtype=np.float32))  # the body rolls and pitches
    truth, cam = env.truth, env.camera_pose
    mount = SensorEstimator.encoder_mount(truth, env.camera, cam)
    got = mount.camera_pose(Pose.from_quaternion(np.asarray(truth.observer.position), truth.observer.quaternion))
    np.testing.assert_allclose(got.rotation, cam.rotation, atol=1e-9)
    np.testing.assert_allclose(got.position, cam.position, atol=1e-9)
    env.close()


def test_make_estimator_and_config_choices():
    assert isinstance(make_estimator(EnvConfig(), True), OracleEstimator)
    est = make_estimator(EnvConfig(perception="classical", navigation="ideal", radar=None), False)
    assert isinstance(est, SensorEstimator) and est.radar is None and est.velocity_std == 0.0
    fields = {f.name: f for f in dataclasses.fields(EnvConfig)}
    assert set(fields["navigation"].metadata["choices"]) == set(NavigationConfig.PRESETS)
    for name in DetectorConfig.PRESETS:  # every detector preset is accepted by name
        assert EnvConfig(detector=name).detector == (DetectorConfig.preset(name),)
    with pytest.raises(ValueError, match=r"detector: 'great' is not a known preset"):
        EnvConfig(detector="great")
    for name in RadarConfig.PRESETS:  # every radar preset by name, a mapping of fields, or None
        assert EnvConfig(radar=name).radar == RadarConfig.preset(name)
    moved = EnvConfig(radar={"mounting_location": [0.0, -200.0, 2.0], "boresight_azimuth_deg": 90.0})
    assert moved.radar.mounting_location == (0.0, -200.0, 2.0) and moved.radar.boresight_azimuth_deg == 90.0
    assert EnvConfig.from_dict({"radar": {"update_rate": 2.0}}).radar.update_rate == 2.0
    assert EnvConfig(radar=None).radar is None
    with pytest.raises(ValueError, match=r"radar: 'great' is not a known preset"):
        EnvConfig(radar="great")
    with pytest.raises(ValueError, match=r"radar.update_rat: unknown option"):
        EnvConfig(radar={"update_rat": 2.0})
    with pytest.raises(ValueError, match="navigation"):
        EnvConfig(perception="classical", navigation="military")
    with pytest.raises(ValueError, match="time_alignment"):
        SensorEstimator(time_alignment="never")
    with pytest.raises(ValueError, match="velocity_std"):
        SensorEstimator(velocity_std=-1.0)
    with pytest.raises(ValueError, match="radar"):
        SensorEstimator(radar=42)


def test_classical_env_speed_is_reported():
    env = PursuitEnv(perception="classical")
    env.reset(seed=0, options=HOVER)
    t0 = time.perf_counter()
    for _ in range(150):
        env.step(ZERO)
    rate = 150 / (time.perf_counter() - t0)
    env.close()
    print(f"classical env: {rate:.0f} steps/s")
    assert rate > 30  # slower than oracle (exact mask boxes, detector, tracker) but real-time capable


def test_learned_mode_uses_the_shipped_models_in_the_loop():
    """perception='learned': full-resolution patches feed the shipped CNNs; the payload belief
    of a loaded, well-visible target rises, the layout equals oracle's."""
    import numpy as np

    from cuav_env.envs.pursuit import PursuitEnv
    from perception.learned import DEFAULT_DISTANCE, DEFAULT_PAYLOAD, LearnedPayload

    assert DEFAULT_PAYLOAD.is_file() and DEFAULT_DISTANCE.is_file()
    env = PursuitEnv(perception="learned", radar=None, navigation="ideal",
                     target={"model": "inspire", "payload": "hanging", "payload_color": "orange"})
    obs, info = env.reset(seed=0, options={"observer_start": (0, 0, 30, 0.0), "target_start": (15, 0, 30, 0.0)})
    assert obs.shape == PursuitEnv().observation_space.shape
    probs, ranges = [], []
    for _ in range(45):
        obs, _, term, _, info = env.step(np.zeros(4, dtype=np.float32))
        probs.append(info["estimate"]["payload_prob"])
        if info["estimate"]["distance"] is not None:
            ranges.append(info["estimate"]["distance"] / info["truth"]["distance"])
    env.close()
    assert info["estimate"]["has_track"] and probs[-1] > 0.8
    assert 0.6 < float(np.median(ranges)) < 1.4  # the learned range is in the right ballpark
    with pytest.raises(ValueError, match="expected an ImagePatch"):
        LearnedPayload().prob_loaded(np.zeros((8, 8, 3), dtype=np.uint8))


def test_the_world_covariance_carries_the_own_position_error_and_the_relative_sigma_does_not():
    env = PursuitEnv(EnvConfig(perception="surrogate"))
    try:
        _, info = _run(env, 60, options=HOVER)
        per = env.estimator.perception
        t = info["estimate"]["t"]
        target = per.estimate(t)
        assert target is not None and target.own_position_cov is not None
        world = np.asarray(info["estimate"]["covariance"])
        assert world[:3, :3] == pytest.approx(target.covariance[:3, :3] + target.own_position_cov)
        assert world[3:, 3:] == pytest.approx(target.covariance[3:, 3:])
        # the observation's σ is of the position relative to the own estimate: the track filter's alone (the
        # vertical σ and the horizontal variance do not depend on the heading's yaw)
        sx, sy, sz = env.estimator.estimate(t).pos_std_heading
        P = target.covariance
        assert sz == pytest.approx(math.sqrt(P[2, 2])) and sx * sx + sy * sy == pytest.approx(P[0, 0] + P[1, 1])
        assert world[2, 2] > P[2, 2] + 0.1  # the consumer GNSS's altitude error is not in it
    finally:
        env.close()


@pytest.mark.parametrize("gnss", [
    {"bias_std_horizontal": 1.0, "bias_std_vertical": 2.0},  # a random walk from a drawn initial bias
    {"bias_model": "gauss_markov", "bias_std_horizontal": 1.0, "bias_std_vertical": 2.0, "bias_time_constant_s": 20.0},
])
def test_the_own_error_covariance_matches_the_simulated_receiver(gnss):
    """Fixes from NavigationSensors, fed as the estimator feeds them (each when it becomes available, stamped
    when it was taken, after that step's velocity): the own estimate's error scores χ²(3) in the covariance it
    reports, and far more in the filter's own."""
    from cuav_env.sensing import navigation_noise
    from cuav_env.sensors.gnss_imu import NavigationSensors
    from perception.pipeline.own_state import OwnPosition

    config = NavigationConfig.from_dict({"preset": "consumer", "gnss": gnss})
    nav_noise = navigation_noise(config)
    rng = np.random.default_rng(5)
    pos, quat = np.array([0.0, 0.0, 30.0]), np.array([0.0, 0.0, 0.0, 1.0])
    actual, filtered, early = [], [], []
    for _ in range(80):
        sensors = NavigationSensors(config, rng)
        own = OwnPosition(nav_noise, accel_std=3.0)
        last = -math.inf
        for k in range(201):  # 20 s at 10 Hz
            t = 0.1 * k
            sensors.update(t, pos, quat)
            own.add_velocity(t, rng.standard_normal(3) * 0.1, np.eye(3) * 0.01)
            reading = sensors.latest(t)
            if reading is not None and reading.t_stamp > last:
                last = reading.t_stamp
                own.add_fix(reading.t_stamp, np.asarray(reading.position_world_estimate, dtype=float))
            if k == 20:  # 2 s in: the first fixes' share of the drawn bias still counts
                e = own.state(t)[0] - pos
                early.append(e @ np.linalg.solve(own.common_cov(t), e))
        e = own.state(20.0)[0] - pos
        actual.append(e @ np.linalg.solve(own.common_cov(20.0), e))
        filtered.append(e @ np.linalg.solve(own.state(20.0)[2], e))
    assert np.mean(actual) == pytest.approx(3.0, rel=0.2) and np.mean(early) == pytest.approx(3.0, rel=0.2)
    assert np.mean(filtered) > 5 * np.mean(actual)  # the drawn bias (1 m / 2 m) is far outside the filter's σ


def test_a_side_stream_is_fixed_by_the_streams_state_and_its_tag_and_leaves_the_stream_alone():
    from cuav_env.sensing import side_stream

    rng = np.random.default_rng(7)
    state = rng.bit_generator.state
    spawned = rng.bit_generator.seed_seq.n_children_spawned
    a = side_stream(rng, 1).random(4)
    assert rng.bit_generator.state == state and rng.bit_generator.seed_seq.n_children_spawned == spawned
    assert np.array_equal(a, side_stream(np.random.default_rng(7), 1).random(4))  # the same state, the same draws
    assert not np.array_equal(a, side_stream(rng, 2).random(4))  # another tag, another stream
    rng.random()
    assert not np.array_equal(a, side_stream(rng, 1).random(4))  # another state, another stream
