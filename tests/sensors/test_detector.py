"""Detector model: perfect preset, detection curve, jitter, false alarms, clipping, determinism."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cuav_env.sensors.detector import DetectorConfig, DetectorModel, TruthBox, pd_curve
from perception.validation import ConfigError

SIZE = (1920, 1080)


def box(cx: float, cy: float, w: float, h: float) -> tuple[float, float, float, float]:
    return (cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2)


def test_perfect_preset_returns_exact_boxes_without_misses_or_false_alarms() -> None:
    model = DetectorModel("perfect")
    rng = np.random.default_rng(0)
    truth = [TruthBox(1, (100.1, 200.3, 100.9, 200.7)), TruthBox(2, (0.0, 0.0, 37.5, 20.25), 0.3, True),
             TruthBox(3, (1900.0, 1070.0, 1920.0, 1080.0), 0.05)]
    for _ in range(300):
        dets = model.detect(truth, 1.5, SIZE, rng)
        assert sorted((d.truth_id, d.box) for d in dets) == sorted((tb.truth_id, tb.box) for tb in truth)
        assert all(d.confidence == 1.0 and d.t == 1.5 for d in dets)
    assert model.detect([], 0.0, SIZE, rng) == []


def test_detection_rate_follows_pd_curve() -> None:
    model = DetectorModel("default")
    rng = np.random.default_rng(1)
    n = 3000
    for w in (3.0, 5.0, 7.0, 9.0, 12.0, 25.0):
        truth = [TruthBox(0, box(960, 540, w, w / 2))]
        hits = sum(len([d for d in model.detect(truth, 0.0, SIZE, rng) if d.truth_id == 0]) for _ in range(n))
        p = float(pd_curve(w))
        assert abs(hits / n - p) < 4 * math.sqrt(p * (1 - p) / n) + 1e-3, (w, hits / n, p)


def test_pd_curve_shape() -> None:
    cfg = DetectorConfig.preset("default")
    w = np.linspace(0, 100, 501)
    p = pd_curve(w, cfg)
    assert np.all(np.diff(p) >= 0) and p[-1] == pytest.approx(cfg.p_max, abs=1e-6)
    assert float(pd_curve(cfg.w50_px, cfg)) == pytest.approx(cfg.p_max / 2)
    assert 6.0 <= cfg.w50_px <= 8.0
    step = pd_curve([4.9, 5.0], cfg.replace(w50_px=5.0, k_px=0.0))
    assert step[0] == 0.0 and step[1] == cfg.p_max


def test_occlusion_and_truncation_lower_the_detection_probability() -> None:
    model = DetectorModel("default")
    b = box(500, 500, 30, 15)
    full = model.p_detect(TruthBox(0, b))
    half = model.p_detect(TruthBox(0, b, visible_fraction=0.5))
    trunc = model.p_detect(TruthBox(0, b, truncated=True))
    assert full > half > 0.0 and trunc < full
    assert model.p_detect(TruthBox(0, b, visible_fraction=0.1)) == 0.0
    assert DetectorModel("perfect").p_detect(TruthBox(0, b, visible_fraction=0.0)) == 0.0


def test_jitter_std_is_proportional_to_size() -> None:
    cfg = DetectorConfig.preset("default").replace(p_max=1.0, w50_px=0.0, k_px=0.0, fa_rate=0.0)
    model = DetectorModel(cfg)
    rng = np.random.default_rng(2)
    stds = {}
    for w in (40.0, 160.0):
        truth = [TruthBox(0, box(960, 540, w, w / 2))]
        errs = np.array([[d.center[0] - 960, d.width - w] for _ in range(4000)
                         for d in model.detect(truth, 0.0, SIZE, rng)])
        sx, _, sw, _ = model.jitter_sigma(w, w / 2)
        assert errs[:, 0].std() == pytest.approx(sx, rel=0.06)
        assert errs[:, 1].std() == pytest.approx(sw, rel=0.06)
        assert abs(errs[:, 0].mean()) < 4 * sx / math.sqrt(len(errs))
        stds[w] = errs[:, 0].std()
    assert stds[160.0] / stds[40.0] == pytest.approx(4.0, rel=0.1)


def test_false_alarm_count_is_poisson_with_the_configured_rate() -> None:
    rate = 0.7
    model = DetectorModel(DetectorConfig.preset("default").replace(fa_rate=rate))
    rng = np.random.default_rng(3)
    n = 5000
    counts = np.array([len(model.detect([], 0.0, SIZE, rng)) for _ in range(n)])
    assert abs(counts.mean() - rate) < 4 * math.sqrt(rate / n)
    assert counts.var() == pytest.approx(rate, rel=0.1)


def test_false_alarms_have_lower_confidence_than_true_detections() -> None:
    model = DetectorModel(DetectorConfig.preset("default").replace(fa_rate=2.0))
    rng = np.random.default_rng(4)
    true_c, fa_c = [], []
    for _ in range(2000):
        for d in model.detect([TruthBox(5, box(800, 400, 30, 15))], 0.0, SIZE, rng):
            (true_c if d.truth_id == 5 else fa_c).append(d.confidence)
    assert np.mean(fa_c) < np.mean(true_c) - 0.2
    assert all(0.0 <= c <= 1.0 for c in true_c + fa_c)
    small = [model.mean_confidence(w) for w in (5, 20, 80)]
    assert small[0] < small[1] < small[2]


def test_all_boxes_lie_inside_the_image() -> None:
    model = DetectorModel("poor")
    rng = np.random.default_rng(5)
    W, H = SIZE
    for _ in range(500):
        truth = [TruthBox(i, box(rng.uniform(-5, W + 5), rng.uniform(-5, H + 5), rng.uniform(3, 200),
                                 rng.uniform(3, 100)), truncated=True) for i in range(3)]
        truth = [t for t in truth if t.box[2] > 0 and t.box[0] < W and t.box[3] > 0 and t.box[1] < H]
        for d in model.detect(truth, 0.0, SIZE, rng):
            x0, y0, x1, y1 = d.box
            assert 0.0 <= x0 < x1 <= W and 0.0 <= y0 < y1 <= H


def test_false_alarms_follow_the_clutter_map() -> None:
    model = DetectorModel(DetectorConfig.preset("default").replace(fa_rate=5.0))
    rng = np.random.default_rng(6)
    clutter = np.zeros((9, 16))
    clutter[6:] = 1.0  # only the bottom third is clutter
    ys = [d.center[1] for _ in range(300) for d in model.detect([], 0.0, SIZE, rng, clutter=clutter)]
    assert len(ys) > 1000 and min(ys) >= 720 - 60  # centres in the map's cells (box half-height aside)


def test_deterministic_with_the_same_seed() -> None:
    model = DetectorModel("poor")
    truth = [TruthBox(0, box(300, 300, 12, 6)), TruthBox(1, box(1000, 600, 50, 20), 0.7)]

    def run(seed: int) -> list:
        rng = np.random.default_rng(seed)
        return [model.detect(truth, k / 30, SIZE, rng) for k in range(50)]

    assert run(7) == run(7)
    assert run(7) != run(8)


def test_bad_inputs_name_the_field() -> None:
    with pytest.raises(ConfigError, match="detector"):
        DetectorModel("perfekt")
    with pytest.raises(ConfigError, match="p_max"):
        DetectorModel({"p_max": 1.5})
    with pytest.raises(ConfigError, match="conf_large"):
        DetectorConfig(conf_small=0.9, conf_large=0.5)
    with pytest.raises(ValueError, match="visible_fraction"):
        TruthBox(0, (0, 0, 1, 1), visible_fraction=1.5)
    with pytest.raises(ValueError, match="box"):
        TruthBox(0, (5, 0, 1, 1))
    model = DetectorModel()
    with pytest.raises(ValueError, match="image_size"):
        model.detect([], 0.0, (0, 10), np.random.default_rng())
    with pytest.raises(ValueError, match="rng"):
        model.detect([], 0.0, SIZE, 3)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="clutter"):
        DetectorModel(DetectorConfig(fa_rate=50.0)).detect([], 0.0, SIZE, np.random.default_rng(),
                                                           clutter=-np.ones((2, 2)))
