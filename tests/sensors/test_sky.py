"""Procedural sky: ROI == crop of the full frame, physical look, direction-only clouds, seeds."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cuav_env.sensors.sky import SkyConfig, composite, ray_directions, sky_image, sun_direction
from perception.validation import ConfigError

W, H = 640, 360
F = (W / 2) / math.tan(math.radians(41.0))
INTR = (F, F, W / 2, H / 2)


def rotation(yaw: float, pitch: float, roll: float = 0.0) -> np.ndarray:
    """Camera-to-world rotation (camera x right, y down, z forward; world ENU)."""
    fwd = np.array([math.cos(pitch) * math.cos(yaw), math.cos(pitch) * math.sin(yaw), math.sin(pitch)])
    right = np.array([math.sin(yaw), -math.cos(yaw), 0.0])
    down = np.cross(fwd, right)
    R = np.stack([right, down, fwd], axis=1)
    c, s = math.cos(roll), math.sin(roll)
    return R @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


VIEWS = [(0.3, 0.1, 0.0), (2.2, 0.7, 0.3), (-1.0, -0.2, -0.5), (0.0, math.pi / 2 - 0.01, 0.0)]
ROIS = [(0, 0, 40, 30), (300, 170, 340, 200), (600, 330, 640, 360), (0, 179, 640, 181), (317, 0, 318, 360),
        (123, 45, 501, 290)]


@pytest.mark.parametrize("preset", sorted(SkyConfig.PRESETS))
def test_roi_equals_crop_of_full_frame(preset: str) -> None:
    cfg = SkyConfig.preset(preset)
    for yaw, pitch, roll in VIEWS:
        R = rotation(yaw, pitch, roll)
        full = sky_image(cfg, R, INTR, (0, 0, W, H))
        assert full.shape == (H, W, 3) and full.dtype == np.uint8
        for roi in ROIS:
            x0, y0, x1, y1 = roi
            part = sky_image(cfg, R, INTR, roi)
            assert np.array_equal(part, full[y0:y1, x0:x1]), (preset, (yaw, pitch, roll), roi)


def test_zenith_is_bluer_and_darker_than_horizon() -> None:
    cfg = SkyConfig.preset("clear").replace(sun_elevation_deg=-30.0)  # no glow in either view
    up = sky_image(cfg, rotation(0.0, math.pi / 2 - 1e-3), INTR, (310, 170, 330, 190)).mean((0, 1))
    # A pixel row a few degrees above the horizon of a level camera.
    v = int(H / 2 - F * math.tan(math.radians(4.0)))
    hor = sky_image(cfg, rotation(0.0, 0.0), INTR, (310, v, 330, v + 1)).mean((0, 1))
    assert up[2] / up.sum() > hor[2] / hor.sum() + 0.05  # bluer
    assert up.sum() < hor.sum() - 60  # darker


def test_below_horizon_haze_is_used_for_undrawn_ground_pixels() -> None:
    cfg = SkyConfig.preset("clear")
    down = sky_image(cfg, rotation(0.0, -math.pi / 2 + 1e-3), INTR, (310, 170, 330, 190)).mean((0, 1))
    assert np.allclose(down / 255.0, cfg.below_rgb, atol=0.03)


def test_sun_glow_brightens_toward_the_sun() -> None:
    cfg = SkyConfig.preset("clear")
    s = sun_direction(cfg)
    yaw, pitch = math.atan2(s[1], s[0]), math.asin(s[2])
    img = sky_image(cfg, rotation(yaw, pitch), INTR, (0, 0, W, H)).astype(float).sum(-1)
    assert img[H // 2, W // 2] > img[H // 2, 20] + 30  # centre (the sun) brighter than 35 deg away


def test_clouds_vary_with_direction() -> None:
    R = rotation(0.4, 0.8)
    clear = sky_image(SkyConfig.preset("clear"), R, INTR, (0, 0, W, H)).astype(float)
    cloudy = sky_image(SkyConfig.preset("cloudy"), R, INTR, (0, 0, W, H)).astype(float)
    # Clear: a smooth gradient (small local differences). Cloudy: cloud edges everywhere.
    assert np.abs(np.diff(cloudy, axis=1)).mean() > 3 * np.abs(np.diff(clear, axis=1)).mean()
    assert (cloudy - clear).std() > 10


def test_clouds_depend_on_the_ray_direction_only() -> None:
    """The same world direction seen by two cameras (different orientation) has the same colour.

    Rolling the camera by 180 deg about its axis maps pixel (i, j) to (H-1-i, W-1-j) exactly.
    The API takes no camera position: the clouds are a function of direction alone.
    """
    cfg = SkyConfig.preset("cloudy")
    for yaw, pitch in [(0.4, 0.8), (2.0, 0.3)]:
        a = sky_image(cfg, rotation(yaw, pitch, 0.0), INTR, (0, 0, W, H)).astype(int)
        b = sky_image(cfg, rotation(yaw, pitch, math.pi), INTR, (0, 0, W, H)).astype(int)
        diff = np.abs(a - b[::-1, ::-1])
        assert diff.max() <= 3 and diff.mean() < 0.05
        da = ray_directions(rotation(yaw, pitch, 0.0), INTR, (0, 0, W, H))
        db = ray_directions(rotation(yaw, pitch, math.pi), INTR, (0, 0, W, H))
        assert np.allclose(da, db[::-1, ::-1], atol=1e-5)


def test_deterministic_by_seed() -> None:
    R = rotation(1.0, 0.6)
    cfg = SkyConfig.preset("cloudy")
    a = sky_image(cfg, R, INTR, (0, 0, W, H))
    assert np.array_equal(a, sky_image(cfg, R, INTR, (0, 0, W, H)))
    assert np.array_equal(sky_image(cfg.replace(seed=5), R, INTR, (0, 0, W, H)),
                          sky_image(cfg, R, INTR, (0, 0, W, H), seed=5))
    other = sky_image(cfg, R, INTR, (0, 0, W, H), seed=1)
    assert np.abs(a.astype(int) - other).mean() > 5


def test_low_resolution_frame_looks_like_the_full_resolution_one() -> None:
    R = rotation(0.5, 0.25)
    for preset in ("clear", "cloudy", "dusk"):
        cfg = SkyConfig.preset(preset)
        full = sky_image(cfg, R, INTR, (0, 0, W, H)).astype(float)
        small = sky_image(cfg, R, INTR, (0, 0, W, H), out_size=(W // 4, H // 4)).astype(float)
        # Compared over 40 x 40 full-resolution blocks (point sampling vs box filter at cloud edges
        # differs pixel by pixel; the look, i.e. the local mean colour, must not).
        a = full.reshape(H // 40, 40, W // 40, 40, 3).mean((1, 3))
        b = small.reshape(H // 40, 10, W // 40, 10, 3).mean((1, 3))
        assert np.abs(a - b).mean() < 3.0, preset
        assert np.abs(a.mean((0, 1)) - b.mean((0, 1))).max() < 3.0, preset


def test_composite_fills_only_undrawn_pixels() -> None:
    rgb = np.full((4, 5, 4), 7, dtype=np.uint8)
    seg = np.zeros((4, 5), dtype=np.int32)
    seg[1, 2] = -1
    sky = np.full((4, 5, 3), 200, dtype=np.uint8)
    out = composite(rgb, seg, sky)
    assert out.shape == (4, 5, 3)
    assert (out[1, 2] == 200).all() and (out[0, 0] == 7).all() and (out == 200).sum() == 3
    with pytest.raises(ValueError, match="seg"):
        composite(rgb, seg[:3], sky)


def test_bad_inputs_name_the_field() -> None:
    with pytest.raises(ConfigError, match="cloud_cover"):
        SkyConfig(cloud_cover=1.5)
    with pytest.raises(ConfigError, match="zenith_rgb"):
        SkyConfig.from_dict({"zenith_rgb": [0.1, 0.2]})
    with pytest.raises(ConfigError, match="preset"):
        SkyConfig.preset("cloudly")
    with pytest.raises(ValueError, match="roi"):
        sky_image(SkyConfig(), np.eye(3), INTR, (10, 10, 5, 20))
    with pytest.raises(ValueError, match="R_wc"):
        sky_image(SkyConfig(), np.ones((3, 3)), INTR, (0, 0, 4, 4))
    with pytest.raises(ValueError, match="intrinsics"):
        sky_image(SkyConfig(), np.eye(3), (0.0, 1.0, 2.0, 3.0), (0, 0, 4, 4))
    with pytest.raises(ValueError, match="seed"):
        sky_image(SkyConfig(), np.eye(3), INTR, (0, 0, 4, 4), seed=-1)
