"""Camera: intrinsics agree with the renderer; an ROI render is the crop of the full frame."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cuav_env.camera_config import CameraConfig
from cuav_env.envs.pursuit import PursuitEnv
from cuav_env.sensors.camera import ImageEffects
from cuav_env.sensors.weather import WeatherConfig


@pytest.fixture(scope="module")
def scene():
    env = PursuitEnv(camera={"width": 480, "height": 270, "hfov_deg": 82.0}, sensor="ideal")
    env.reset(seed=0, options={"observer_start": (0, 0, 12, 0.2), "target_start": (9, 3, 12.5, 0.0)})
    yield env
    env.close()


ROIS = [(0, 0, 37, 23), (443, 0, 480, 31), (0, 240, 50, 270), (455, 250, 480, 270), (200, 120, 260, 161),
        (100, 100, 101, 101), (0, 0, 480, 270)]


@pytest.mark.parametrize("roi", ROIS)
def test_roi_render_equals_crop_of_full_frame(scene, roi):
    cam, pose = scene.camera, scene.camera_pose
    full = cam.render(pose)
    part = cam.render_roi(pose, roi)
    x0, y0, x1, y1 = roi
    assert np.array_equal(part.seg, full.seg[y0:y1, x0:x1])
    assert int(np.abs(part.rgb.astype(int) - full.rgb[y0:y1, x0:x1].astype(int)).max()) == 0


@pytest.mark.parametrize("weather", ["rainy", "snowy", "foggy"])
def test_roi_equals_crop_with_weather(scene, weather):
    cam, pose = scene.camera, scene.camera_pose
    fx = ImageEffects(WeatherConfig.preset(weather), None, seed=5, frame_index=3)
    full = cam.render(pose, effects=fx)
    for x0, y0, x1, y1 in ROIS[:5]:
        part = cam.render_roi(pose, (x0, y0, x1, y1), effects=fx)
        assert int(np.abs(part.rgb.astype(int) - full.rgb[y0:y1, x0:x1].astype(int)).max()) == 0


def test_target_box_is_where_the_renderer_draws_it(scene):
    """Exact (mask) box vs projection through fx, fy, cx, cy: the intrinsics are the renderer's."""
    truth = scene.truth
    full = scene.camera.render(scene.camera_pose)
    ys, xs = np.nonzero(full.seg == scene.target.body_id)
    assert len(xs) > 30
    x0, y0, x1, y1 = truth.box
    assert x0 - 1 <= xs.min() and xs.max() + 1 <= x1 + 1 and y0 - 1 <= ys.min() and ys.max() + 1 <= y1 + 1
    k = scene.camera.intrinsics
    centre = np.array(scene.target.read_state().position)
    pc = (centre - scene.camera_pose.position) @ scene.camera_pose.rotation
    u, v = k.cx + k.fx * pc[0] / pc[2], k.cy + k.fy * pc[1] / pc[2]
    assert abs(u - xs.mean()) < 3 and abs(v - ys.mean()) < 3


def test_presets_and_intrinsics():
    sim, flight = CameraConfig.preset("sim"), CameraConfig.preset("flight")
    assert (sim.width, sim.height, sim.hfov_deg, sim.fps) == (1920, 1080, 82.0, 30.0)
    assert flight.hfov_deg == 62.7
    hd720 = CameraConfig.preset("hd720")  # a lower-resolution camera: a shorter focal length in pixels
    assert (hd720.width, hd720.height, hd720.hfov_deg) == (1280, 720, 82.0)
    env = PursuitEnv(camera={"preset": "sim"})
    k = env.camera.intrinsics
    env.close()
    assert k.fx == pytest.approx(960 / math.tan(math.radians(41))) and k.fx == k.fy
    assert k.fx == pytest.approx(1104.4, abs=0.1)  # ~1104 px: the figure the perception targets use


def test_gimbal_keeps_the_camera_level_and_fixed_mount_follows_the_body():
    for mount, expect_level in (("gimbal", True), ("fixed", False)):
        env = PursuitEnv(camera={"mount": mount, "tilt_deg": -10})
        env.reset(seed=0)
        for _ in range(20):  # accelerate hard: the body pitches
            env.step(np.array([1.0, 0.0, 0.0, 0.0], dtype=np.float32))
        rot = env.camera_pose.rotation
        env.close()
        x_c = rot[:, 0]  # image right, in the world
        pitch_down = math.degrees(math.asin(rot[2, 2]))  # optical axis elevation
        assert (abs(x_c[2]) < 1e-9) == expect_level
        if expect_level:
            assert pitch_down == pytest.approx(-10.0, abs=1e-6)
        else:
            assert pitch_down < -15.0  # body pitched nose-down adds to the tilt


def test_roi_with_jpeg_noise_and_motion_blur_matches_the_full_frame(scene):
    """JPEG blocks and blur reach across pixels: the ROI is rendered with a margin, so it
    still matches the crop of the full frame (within 2 levels)."""
    from cuav_env.sensors.weather import SensorConfig

    cam, pose = scene.camera, scene.camera_pose
    fx = ImageEffects(WeatherConfig.preset("rainy"), SensorConfig.preset("default"), seed=2, frame_index=1,
                      blur_px=(3.0, -1.5))
    full = cam.render(pose, effects=fx)
    for x0, y0, x1, y1 in ROIS[:5]:
        part = cam.render_roi(pose, (x0, y0, x1, y1), effects=fx)
        diff = np.abs(part.rgb.astype(int) - full.rgb[y0:y1, x0:x1].astype(int))
        assert int(diff.max()) <= 2 and float((diff > 0).mean()) < 0.05
