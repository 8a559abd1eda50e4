"""The ground pan-tilt camera: config checks, head motion, encoder readings, frame clock, and in the env."""

from __future__ import annotations

import math

import numpy as np
import pybullet as p
import pytest

from cuav_env.camera_config import GroundCameraConfig
from cuav_env.config import ConfigError, EnvConfig
from cuav_env.envs.pursuit import PursuitEnv
from cuav_env.sensors.ground_camera import GroundCamera

ZERO = np.zeros(4, dtype=np.float32)


@pytest.fixture(scope="module")
def client():
    cid = p.connect(p.DIRECT)
    yield cid
    p.disconnect(cid)


def test_config_presets_and_errors_name_the_field():
    assert GroundCameraConfig.preset("wide").hfov_deg == 20.0
    assert GroundCameraConfig.preset("perfect").pointing_std_deg == 0.0
    assert GroundCameraConfig().pointing_std_deg == pytest.approx(math.hypot(0.05, 0.01))
    with pytest.raises(ConfigError, match="tilt_limits_deg"):
        GroundCameraConfig(tilt_limits_deg=(30.0, 10.0)).validate()
    with pytest.raises(ConfigError, match="ground_camera.home_tilt_deg"):
        EnvConfig.from_dict({"perception": "classical", "ground_camera": {"home_tilt_deg": 88.0}})
    with pytest.raises(ConfigError, match="ground_camera.hfov_deg"):
        EnvConfig.from_dict({"perception": "classical", "ground_camera": {"hfov_deg": 0.1}})
    with pytest.raises(ConfigError, match=r"ground_camera: 'zoom'.*\['default', 'perfect', 'wide'\]"):
        EnvConfig.from_dict({"perception": "classical", "ground_camera": "zoom"})
    with pytest.raises(ConfigError, match="ground_camera.*perception='oracle'"):
        EnvConfig.from_dict({"ground_camera": "default"})
    assert EnvConfig.from_dict({"perception": "surrogate", "ground_camera": "wide"}).ground_camera.hfov_deg == 20.0


def test_pointed_at_a_point_it_images_it_in_the_centre(client):
    gc = GroundCamera(client, GroundCameraConfig())
    target = np.array([200.0, 80.0, 60.0])
    for _ in range(200):
        gc.point_at(target, 1 / 30)
    uv, z = gc.camera.project(target[None], gc.pose())
    k = gc.intrinsics
    assert z[0] > 0
    np.testing.assert_allclose(uv[0], (k.cx, k.cy), atol=1e-6)
    above = gc.camera.project((target + [0.0, 0.0, 5.0])[None], gc.pose())[0][0]
    assert above[1] < k.cy  # up in the world is up in the image


def test_the_head_turns_at_its_rates_the_short_way_and_inside_its_limits(client):
    cfg = GroundCameraConfig(pan_rate_deg_s=90.0, tilt_rate_deg_s=60.0, tilt_limits_deg=(-20.0, 45.0),
                             home_pan_deg=170.0, home_tilt_deg=0.0)
    gc = GroundCamera(client, cfg, position=(0.0, 0.0, 0.0))
    behind_west = np.array([-100.0, -30.0, 200.0])  # pan -163 deg: 27 deg the short way round through 180
    gc.point_at(behind_west, 0.1)
    assert math.degrees(gc.pan) == pytest.approx(179.0)  # +9 deg in 0.1 s, not -9
    assert math.degrees(gc.tilt) == pytest.approx(6.0)
    for _ in range(50):
        gc.point_at(behind_west, 0.1)
    assert math.degrees(gc.pan) == pytest.approx(math.degrees(math.atan2(-30.0, -100.0)))
    assert math.degrees(gc.tilt) == pytest.approx(45.0)  # wants 62 deg, stops at its limit
    before = (gc.pan, gc.tilt)
    gc.point_at(None, 0.1)  # no belief: it holds still
    assert (gc.pan, gc.tilt) == before
    gc.reset(np.random.default_rng(0))
    assert (math.degrees(gc.pan), math.degrees(gc.tilt)) == pytest.approx((170.0, 0.0))
    with pytest.raises(ValueError, match="dt"):
        gc.point_at(behind_west, 0.0)
    with pytest.raises(ValueError, match="target"):
        gc.point_at((1.0, 2.0), 0.1)


def test_readings_carry_a_per_episode_bias_and_noise(client):
    gc = GroundCamera(client, GroundCameraConfig(pointing_bias_std_deg=0.05, pointing_noise_std_deg=0.01))
    rng = np.random.default_rng(4)
    biases, noise = [], []
    for _ in range(400):
        gc.reset(rng)
        r = [gc.reading(0.0) for _ in range(5)]
        err = np.degrees([[x.pan - gc.pan, x.tilt - gc.tilt] for x in r])  # (5, 2): pan, tilt
        biases.append(err.mean(axis=0))
        noise.append(err.std(axis=0, ddof=1))
    np.testing.assert_allclose(np.std(biases, axis=0), [0.05, 0.05], rtol=0.15)
    np.testing.assert_allclose(np.mean(noise, axis=0), [0.0094, 0.0094], rtol=0.15)  # E[s] of 5 samples: 0.94 σ
    assert abs(np.corrcoef(np.array(biases).T)[0, 1]) < 0.15  # pan and tilt biases drawn apart
    perfect = GroundCamera(client, GroundCameraConfig.preset("perfect"))
    perfect.reset(rng)
    r = perfect.reading(1.5)
    assert (r.t, r.pan, r.tilt) == (1.5, perfect.pan, perfect.tilt)
    np.testing.assert_array_equal(r.position, perfect.position)
    with pytest.raises(ValueError, match="rng"):
        perfect.reset(3)


def test_the_pipeline_assumes_the_heads_data_sheet_and_the_same_pose(client):
    from perception.pipeline import GroundCameraReading
    from perception.pipeline.config import GROUND_POINTING_STD_DEG
    from perception.pipeline.ground_camera import ground_camera_pose

    assert GroundCameraConfig().pointing_std_deg == pytest.approx(GROUND_POINTING_STD_DEG, abs=5e-4)
    gc = GroundCamera(client, GroundCameraConfig(home_pan_deg=-35.0, home_tilt_deg=12.0))
    exact = ground_camera_pose(GroundCameraReading(0.0, gc.position, gc.pan, gc.tilt))
    np.testing.assert_allclose(gc.pose().rotation, exact.rotation, atol=1e-12)
    np.testing.assert_allclose(gc.pose().position, exact.position)
    env = PursuitEnv(scenario="radar_cue", perception="classical", ground_camera={"pointing_bias_std_deg": 0.2})
    try:
        assert env.estimator.perception_config.ground_pointing_std_deg == pytest.approx(math.hypot(0.2, 0.01))
    finally:
        env.close()


def test_frames_come_at_its_rate(client):
    gc = GroundCamera(client, GroundCameraConfig(fps=10.0))
    frames = sum(gc.due(k / 30.0) for k in range(90))  # 3 s of 30 Hz steps
    assert frames == 30


def _cue_errors(ground_camera: str | None, seeds: range) -> tuple[np.ndarray, dict, list]:
    env = PursuitEnv(scenario="radar_cue", perception="classical", ground_camera=ground_camera)
    errors, scans = [], []
    info: dict = {}
    try:
        for seed in seeds:
            _, info = env.reset(seed=seed)
            for k in range(120):
                _, _, _, _, info = env.step(ZERO)
                radar = env.estimator.last_inputs.radar
                if radar is not None:
                    scans.append(np.array([m.z for m in radar[1]]))
                pos = info["estimate"].get("position")
                if k >= 45 and pos is not None:
                    errors.append(np.linalg.norm(np.asarray(pos) - np.asarray(info["truth"]["target_position"])))
    finally:
        env.close()
    return np.asarray(errors), info, scans


def test_in_the_env_it_follows_the_cue_sees_the_target_and_sharpens_the_belief():
    """radar_cue: the target 300-400 m from the radar, the observer hovering; 2.5-4 s of each episode."""
    without, _, scans_without = _cue_errors(None, range(3))
    with_camera, info, scans_with = _cue_errors("default", range(3))
    assert len(without) > 100 and len(with_camera) > 100
    # the camera draws from its own stream: the radar saw exactly the same with it as without it
    assert len(scans_with) == len(scans_without) > 50
    for a, b in zip(scans_with, scans_without, strict=True):
        np.testing.assert_array_equal(a, b)
    assert np.median(with_camera) < 0.5 * np.median(without)
    g = info["ground_camera"]
    assert g["frame"]["in_view"] and 300 < g["frame"]["distance"] < 420
    x0, y0, x1, y1 = g["frame"]["box"]
    assert abs(0.5 * (x0 + x1) - 960) < 200 and abs(0.5 * (y0 + y1) - 540) < 200  # the head keeps it near the centre
    assert info["estimate"]["source"] == "fused"
    plain = PursuitEnv(scenario="radar_cue", perception="classical")
    try:
        assert "ground_camera" not in plain.reset(seed=0)[1]
    finally:
        plain.close()


def test_without_a_belief_the_head_stays_home():
    env = PursuitEnv(scenario="radar_cue", perception="classical", radar=None, ground_camera="default")
    _, info = env.reset(seed=1, options={"target_start": (100.0, 150.0, 30.0, 0.0)})  # 30 deg off its home
    for _ in range(30):
        _, _, _, _, info = env.step(ZERO)
    env.close()
    assert not info["estimate"]["has_track"]
    assert (info["ground_camera"]["pan_deg"], info["ground_camera"]["tilt_deg"]) == pytest.approx((0.0, 5.0))


def test_a_second_pipeline_fed_the_same_inputs_reaches_the_same_belief():
    """SensorInputs.feed (the tracking evaluation's shadow pipelines) replays the ground camera's frames too."""
    from perception.pipeline import Perception

    env = PursuitEnv(scenario="radar_cue", perception="classical", ground_camera="default")
    env.reset(seed=2)
    shadow = Perception(env.estimator.perception_config)
    env.estimator.last_inputs.feed(shadow)
    grounds = 0
    for _ in range(60):
        env.step(ZERO)
        inputs = env.estimator.last_inputs
        grounds += inputs.ground is not None
        inputs.feed(shadow)
    own = env.estimator.perception.estimate(2.0)
    env.close()
    assert grounds == 20
    replay = shadow.estimate(2.0)
    assert own is not None and replay is not None
    np.testing.assert_allclose(replay.position, own.position)
    assert shadow.best_track().updates_by_source["ground_camera"] > 0


def test_the_demo_frame_shows_the_ground_cameras_crop_top_left():
    from cuav_env.envs.views import demo_frame

    env = PursuitEnv(scenario="radar_cue", perception="classical", ground_camera="default")
    env.reset(seed=0)
    for _ in range(30):  # the cue after 0.17 s, then the head's slew
        env.step(ZERO)
    g = env.ground_frame
    assert g is not None and g.truth.in_view
    plain = demo_frame(env.camera, env.camera_pose, env.truth, (320, 180), effects=env.effects())
    shown = demo_frame(env.camera, env.camera_pose, env.truth, (320, 180), effects=env.effects(),
                       ground=(g.camera.camera, g.pose, g.truth, g.effects))
    env.close()
    side = 180 // 3
    inset = (slice(8, 8 + side), slice(8, 8 + side))
    assert np.abs(shown[inset].astype(int) - plain[inset].astype(int)).mean() > 5
    rest = (slice(8 + side + 2, 180), slice(0, 320))
    np.testing.assert_array_equal(shown[rest], plain[rest])
