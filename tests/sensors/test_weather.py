"""Weather and sensor effects: ROI == crop, determinism, motion over frames, fog, JPEG, noise."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cuav_env.sensors.weather import (
    FogConfig,
    LensDropsConfig,
    RainConfig,
    SensorConfig,
    SnowConfig,
    WeatherConfig,
    apply_color,
    apply_fog,
    apply_jpeg,
    apply_lens_drops,
    apply_motion_blur,
    apply_noise,
    apply_particles,
    apply_weather,
    motion_blur_kernel,
    range_image,
    roi_margin,
)
from perception.validation import ConfigError

W, H = 960, 540  # the "full frame" of these tests


def scene(seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A textured test image (sky gradient above, noisy ground below, a dark blob) and its range."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:H, 0:W]
    img = np.empty((H, W, 3), dtype=np.float64)
    sky = yy < H // 2
    img[sky] = np.stack([90 + 0.1 * yy, 130 + 0.1 * yy, 220 - 0.05 * yy], -1)[sky]
    img[~sky] = (100 + 40 * rng.random((H, W, 1)) + 20 * np.sin(xx / 17.0)[..., None])[~sky]
    img[200:212, 400:430] = 25
    depth = np.where(sky, np.inf, 40.0 / np.maximum(yy - H / 2 + 0.5, 0.5) * 30.0).astype(np.float32)
    depth[200:212, 400:430] = 80.0
    return np.clip(img, 0, 255).astype(np.uint8), depth


IMG, DEPTH = scene()
ROIS = [(0, 0, 40, 30), (400, 190, 440, 220), (920, 510, 960, 540), (0, 260, 960, 280), (613, 0, 614, 540),
        (137, 301, 529, 477)]


def crop(a: np.ndarray, roi: tuple[int, int, int, int]) -> np.ndarray:
    x0, y0, x1, y1 = roi
    return np.ascontiguousarray(a[y0:y1, x0:x1])


@pytest.mark.parametrize("preset", sorted(WeatherConfig.PRESETS))
def test_exact_effects_roi_equals_crop(preset: str) -> None:
    cfg = WeatherConfig.preset(preset)
    sensor = SensorConfig(read_noise_dn=2.0, shot_noise_gain=0.2)  # noise is exact; blur/JPEG are not
    for frame in (0, 17):
        full = apply_weather(IMG, DEPTH, 0, 0, W, H, frame, cfg, 7, sensor=sensor)
        for roi in ROIS:
            part = apply_weather(crop(IMG, roi), crop(DEPTH, roi), roi[0], roi[1], W, H, frame, cfg, 7,
                                 sensor=sensor)
            assert np.array_equal(part, crop(full, roi)), (preset, frame, roi)


def test_individual_exact_effects_roi_equals_crop() -> None:
    rain, snow, drops = RainConfig(count=3000), SnowConfig(), LensDropsConfig(count=30)
    fulls = {
        "rain": apply_particles(IMG, DEPTH, 0, 0, W, H, 4, rain, 3),
        "snow": apply_particles(IMG, None, 0, 0, W, H, 4, snow, 3),
        "drops": apply_lens_drops(IMG, 0, 0, W, H, 4, drops, 3),
        "noise": apply_noise(IMG, 0, 0, W, H, 4, 3.0, 0.5, 3),
        "fog": apply_fog(IMG, DEPTH, FogConfig(visibility_m=200.0)),
    }
    for roi in ROIS:
        x0, y0 = roi[:2]
        parts = {
            "rain": apply_particles(crop(IMG, roi), crop(DEPTH, roi), x0, y0, W, H, 4, rain, 3),
            "snow": apply_particles(crop(IMG, roi), None, x0, y0, W, H, 4, snow, 3),
            "drops": apply_lens_drops(crop(IMG, roi), x0, y0, W, H, 4, drops, 3),
            "noise": apply_noise(crop(IMG, roi), x0, y0, W, H, 4, 3.0, 0.5, 3),
            "fog": apply_fog(crop(IMG, roi), crop(DEPTH, roi), FogConfig(visibility_m=200.0)),
        }
        for name, part in parts.items():
            assert np.array_equal(part, crop(fulls[name], roi)), (name, roi)


def test_approximate_effects_match_with_the_documented_margin() -> None:
    blur = (9.0, -4.0)
    sensor = SensorConfig(jpeg_quality=60)
    for effect, margin in (("blur", roi_margin(SensorConfig(), blur)), ("jpeg", roi_margin(sensor))):
        full = apply_motion_blur(IMG, blur) if effect == "blur" else apply_jpeg(IMG, 60)
        for x0, y0 in ((400, 190), (57, 33), (700, 333)):
            ex = (x0 - margin, y0 - margin, x0 + 40 + margin, y0 + 30 + margin)
            big = crop(IMG, ex)
            out = apply_motion_blur(big, blur) if effect == "blur" else apply_jpeg(big, 60, ex[0], ex[1])
            inner = out[margin:margin + 30, margin:margin + 40].astype(int)
            assert np.abs(inner - full[y0:y0 + 30, x0:x0 + 40]).max() <= 2, (effect, x0, y0)


def test_deterministic_per_seed_and_frame() -> None:
    cfg = WeatherConfig.preset("rainy")
    a = apply_weather(IMG, DEPTH, 0, 0, W, H, 5, cfg, 1)
    assert np.array_equal(a, apply_weather(IMG, DEPTH, 0, 0, W, H, 5, cfg, 1))
    assert not np.array_equal(a, apply_weather(IMG, DEPTH, 0, 0, W, H, 5, cfg, 2))
    n1 = apply_noise(IMG, 0, 0, W, H, 5, 2.0, 0.0, 1)
    assert np.array_equal(n1, apply_noise(IMG, 0, 0, W, H, 5, 2.0, 0.0, 1))
    assert not np.array_equal(n1, apply_noise(IMG, 0, 0, W, H, 6, 2.0, 0.0, 1))


@pytest.mark.parametrize("kind", ["rain", "snow"])
def test_particles_move_over_frames(kind: str) -> None:
    cfg = RainConfig() if kind == "rain" else SnowConfig()
    flat = np.full((H, W, 3), 60, dtype=np.uint8)
    frames = [apply_particles(flat, None, 0, 0, W, H, f, cfg, 5).astype(int) for f in (10, 11, 90)]
    drawn = [np.abs(f - 60).sum(-1) > 6 for f in frames]
    assert all(d.mean() > 0.002 for d in drawn)  # visible
    assert not np.array_equal(frames[0], frames[1])  # changes every frame
    assert (drawn[0] & drawn[2]).sum() / drawn[0].sum() < 0.5  # and has moved on after a few seconds


def test_snow_flakes_can_hide_a_small_far_target() -> None:
    """A 6 x 6 px dark target at 1080p is, in some frames, covered by a near flake."""
    full_w, full_h = 1920, 1080
    roi = np.full((6, 6, 3), 20, dtype=np.uint8)
    covered = 0
    for f in range(0, 1200, 3):
        out = apply_particles(roi, None, 950, 500, full_w, full_h, f, SnowConfig(), 11)
        covered += bool(out.astype(float).mean() > 20 + 0.5 * (240 - 20))
    assert covered >= 1


def test_particles_are_hidden_behind_nearer_geometry() -> None:
    near = np.full((H, W), 0.05, dtype=np.float32)  # everything 5 cm from the lens
    assert np.array_equal(apply_particles(IMG, near, 0, 0, W, H, 3, RainConfig(), 1), IMG)
    assert not np.array_equal(apply_particles(IMG, None, 0, 0, W, H, 3, RainConfig(), 1), IMG)


def test_lens_drops_persist_over_frames_and_are_replaced_later() -> None:
    cfg = LensDropsConfig(count=10, lifetime_frames=100.0, slide=0.0)
    flat = np.full((H, W, 3), 40, dtype=np.uint8)
    a, b, c = (apply_lens_drops(flat, 0, 0, W, H, f, cfg, 2).astype(int) for f in (30, 31, 430))
    ma, mb, mc = (np.abs(x - 40).sum(-1) > 10 for x in (a, b, c))
    assert ma.mean() > 0.001
    assert (ma & mb).sum() / ma.sum() > 0.8  # same drops one frame later
    assert (ma & mc).sum() / ma.sum() < 0.5  # replaced after several lifetimes


def test_fog_attenuation_increases_with_range() -> None:
    vis = 300.0
    black = np.zeros((1, 6, 3), dtype=np.uint8)
    ranges = np.array([[0.0, 50.0, 150.0, 300.0, 900.0, np.inf]], dtype=np.float32)
    out = apply_fog(black, ranges, FogConfig(visibility_m=vis, color_rgb=(1.0, 1.0, 1.0))).astype(float)
    contrast = 1.0 - out[0, :, 0] / 255.0  # black object against a white fog
    assert np.all(np.diff(contrast[:5]) < 0) and np.all(np.diff(contrast) <= 0)
    assert contrast[0] == 1.0 and contrast[-1] == 0.0
    assert abs(contrast[3] - 0.02) < 0.005  # Koschmieder: 2 % contrast at the visibility
    capped = apply_fog(black, ranges, FogConfig(visibility_m=vis, color_rgb=(1, 1, 1), max_range_m=300.0))
    assert capped[0, 5, 0] == capped[0, 3, 0]


def test_jpeg_quality_lowers_psnr_monotonically() -> None:
    def psnr(q: int) -> float:
        mse = np.mean((apply_jpeg(IMG, q).astype(float) - IMG) ** 2)
        return 10 * math.log10(255.0**2 / mse)

    values = [psnr(q) for q in (95, 80, 60, 40, 20, 5)]
    assert all(a > b for a, b in zip(values, values[1:], strict=False)), values


def test_noise_statistics_follow_the_model() -> None:
    flat = np.full((200, 300, 3), 100, dtype=np.uint8)
    out = apply_noise(flat, 0, 0, 300, 200, 0, 2.0, 0.1, 9).astype(float) - 100
    expected = math.sqrt(2.0**2 + 0.1 * 100)
    assert abs(out.std() - expected) / expected < 0.05
    assert abs(out.mean()) < 0.1
    # Channels and neighbouring pixels are independent.
    assert abs(np.corrcoef(out[..., 0].ravel(), out[..., 1].ravel())[0, 1]) < 0.03
    assert abs(np.corrcoef(out[:, :-1, 0].ravel(), out[:, 1:, 0].ravel())[0, 1]) < 0.03


def test_motion_blur_kernel_and_direction() -> None:
    k = motion_blur_kernel((6.0, 0.0))
    assert k.shape[0] == k.shape[1] and k.shape[0] % 2 == 1
    assert abs(k.sum() - 1.0) < 1e-6
    edge = np.zeros((40, 40, 3), dtype=np.uint8)
    edge[20:] = 200  # horizontal edge: a horizontal blur leaves it sharp, a vertical one does not
    assert np.array_equal(apply_motion_blur(edge, (8.0, 0.0)), edge)
    assert not np.array_equal(apply_motion_blur(edge, (0.0, 8.0)), edge)


def test_color_shift_dims_and_desaturates() -> None:
    cfg = WeatherConfig.preset("rainy").color
    out = apply_color(IMG, cfg).astype(float)
    src = IMG.astype(float)
    assert out.mean() < src.mean()
    assert (out.max(-1) - out.min(-1)).mean() < (src.max(-1) - src.min(-1)).mean()


def test_clear_preset_changes_nothing_and_low_resolution_frames_work() -> None:
    assert np.array_equal(apply_weather(IMG, None, 0, 0, W, H, 3, WeatherConfig.preset("clear"), 1), IMG)
    small = IMG[::2, ::2].copy()
    for preset in ("rainy", "snowy", "foggy", "sunny"):
        out = apply_weather(small, DEPTH[::2, ::2].copy(), 0, 0, W, H, 3, WeatherConfig.preset(preset), 1,
                            x1=W, y1=H, sensor=SensorConfig.preset("default"), blur_px=(4.0, 0.0))
        assert out.shape == small.shape and out.dtype == np.uint8


def test_bad_inputs_name_the_field() -> None:
    with pytest.raises(ConfigError, match="preset"):
        WeatherConfig.preset("stormy")
    with pytest.raises(ConfigError, match="fog.visibility_m"):
        WeatherConfig.from_dict({"fog": {"visibility_m": -1.0}})
    with pytest.raises(ConfigError, match="far_m"):
        RainConfig(near_m=5.0, far_m=1.0)
    with pytest.raises(ConfigError, match="jpeg_quality"):
        SensorConfig(jpeg_quality=0)
    with pytest.raises(ValueError, match="depth_m"):
        apply_weather(IMG, None, 0, 0, W, H, 0, WeatherConfig.preset("foggy"), 1)
    with pytest.raises(ValueError, match="image"):
        apply_weather(IMG.astype(np.float32), DEPTH, 0, 0, W, H, 0, WeatherConfig(), 1)
    with pytest.raises(ValueError, match="frame_index"):
        apply_weather(IMG, DEPTH, 0, 0, W, H, -1, WeatherConfig(), 1)
    with pytest.raises(ValueError, match="x0"):
        apply_weather(IMG, DEPTH, 1.5, 0, W, H, 0, WeatherConfig(), 1)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="quality"):
        apply_jpeg(IMG, 101)


def test_range_image_from_z_depth() -> None:
    f = 500.0
    intr = (f, f, W / 2, H / 2)
    z = np.full((H, W), 10.0, dtype=np.float32)
    seg = np.zeros((H, W), dtype=np.int32)
    seg[0, 0] = -1
    r = range_image(z, intr, (0, 0, W, H), seg)
    assert r[0, 0] == np.inf
    centre = r[H // 2, W // 2]
    assert 10.0 <= centre < 10.0001  # on the axis, range == depth
    corner_ray = math.sqrt(((W - 1) / 2 / f) ** 2 + ((H - 1) / 2 / f) ** 2 + 1)
    assert r[-1, -1] == pytest.approx(10.0 * corner_ray, rel=1e-5)
    roi = (400, 190, 440, 220)
    assert np.array_equal(range_image(crop(z, roi), intr, roi), crop(range_image(z, intr, (0, 0, W, H)), roi))
