"""Classical focal-length distance: the published method, the pinhole form, σ model, failure modes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from perception.camera_model import Intrinsics
from perception.distance.classical import (
    ClassicalDistance,
    ClassicalDistanceConfig,
    distance_from_box,
    distance_from_width,
    focal_from_reference,
    range_sigma,
    x_frame_width,
)
from perception.types import Detection
from perception.validation import ConfigError

INTR = Intrinsics.from_hfov(1920, 1080, 82.0)


def _box_of_object(rng_m: float, az: float, width_m: float, height_px: float = 10.0) -> tuple[float, ...]:
    """Pinhole box of an object ``width_m`` wide, perpendicular to the line of sight, on the centre row."""
    c = np.array([math.sin(az), 0.0, math.cos(az)]) * rng_m
    perp = np.array([math.cos(az), 0.0, -math.sin(az)]) * (width_m / 2)
    u0, u1 = (INTR.cx + INTR.fx * p[0] / p[2] for p in (c - perp, c + perp))
    return (min(u0, u1), INTR.cy - height_px / 2, max(u0, u1), INTR.cy + height_px / 2)


def test_published_calibration_round_trip():
    f = focal_from_reference(width_px=40.0, distance_m=12.0, real_width_m=0.5)
    assert f == pytest.approx(960.0)
    assert distance_from_width(40.0, 0.5, f) == pytest.approx(12.0)
    assert distance_from_width(20.0, 0.5, f) == pytest.approx(24.0)  # half the pixels, twice the distance
    est = ClassicalDistance.calibrated(40.0, 12.0, 0.5)
    det = Detection((INTR.cx - 10, INTR.cy - 5, INTR.cx + 10, INTR.cy + 5), 0.9, 0.0)
    assert est.estimate(det, None, INTR)[0] == pytest.approx(24.0)


@pytest.mark.parametrize("rng_m", [20.0, 45.0, 100.0])
@pytest.mark.parametrize("az_deg", [0.0, 15.0, -30.0, 38.0])
def test_pinhole_distance_is_exact_on_a_synthetic_box(rng_m, az_deg):
    box = _box_of_object(rng_m, math.radians(az_deg), 0.5)
    assert distance_from_box(box, 0.5, INTR) == pytest.approx(rng_m, rel=1e-9)
    d, sigma = ClassicalDistance().estimate(Detection(box, 0.9, 0.0), None, INTR)
    assert d == pytest.approx(rng_m, rel=1e-9) and sigma > 0


def test_published_form_equals_intrinsics_form_on_axis_and_reads_short_off_axis():
    on_axis = _box_of_object(50.0, 0.0, 0.5)
    pub = ClassicalDistance("published")
    assert pub.estimate(Detection(on_axis, 0.9, 0.0), None, INTR)[0] == pytest.approx(50.0, rel=1e-4)
    edge = _box_of_object(50.0, math.radians(38.0), 0.5)
    d_pub = pub.estimate(Detection(edge, 0.9, 0.0), None, INTR)[0]
    d_pin = ClassicalDistance().estimate(Detection(edge, 0.9, 0.0), None, INTR)[0]
    assert d_pin == pytest.approx(50.0, rel=1e-9)
    assert d_pub < 0.8 * 50.0  # W·fx/P is the depth of an on-axis box: ~cos(az)² short at the edge


def test_range_sigma_grows_with_distance_squared_for_a_pixel_error():
    cfg = ClassicalDistanceConfig(box_abs_std_px=1.0, box_rel_std=0.0, width_rel_std=0.0)
    s = [range_sigma(d, 0.5 * INTR.fx / d, cfg) for d in (25.0, 50.0, 100.0)]
    assert s[1] / s[0] == pytest.approx(4.0) and s[2] / s[1] == pytest.approx(4.0)
    assert s[2] == pytest.approx(100.0 * 1.0 / (0.5 * INTR.fx / 100.0))  # σ_D = D·σ_P/P
    full = ClassicalDistanceConfig()  # adds detector jitter and the width assumption in quadrature
    assert range_sigma(50.0, 11.0, full) > range_sigma(50.0, 11.0, cfg)


def test_wrong_assumed_width_scales_the_range_and_yaw_changes_the_width():
    box = _box_of_object(40.0, 0.0, 0.32)  # an FPV-sized drone seen with the default 0.5 m assumption
    d, _ = ClassicalDistance().estimate(Detection(box, 0.9, 0.0), None, INTR)
    assert d / 40.0 == pytest.approx(0.5 / 0.32, rel=1e-9)
    w0, w45 = x_frame_width(0.35, 0.24, 0.0), x_frame_width(0.35, 0.24, math.pi / 4)
    assert w0 == pytest.approx(0.35 / math.sqrt(2) + 0.24) and w45 == pytest.approx(0.35 + 0.24)


def test_truncated_box_gets_an_uninformative_sigma():
    est = ClassicalDistance()
    inside = Detection((900.0, 500.0, 920.0, 510.0), 0.9, 0.0)
    cut = Detection((0.0, 500.0, 20.0, 510.0), 0.9, 0.0)
    d1, s1 = est.estimate(inside, None, INTR)
    d2, s2 = est.estimate(cut, None, INTR)
    assert s1 / d1 < 0.3 and s2 / d2 >= 1.0


def test_bad_inputs_name_the_field():
    with pytest.raises(ValueError, match="width_px"):
        focal_from_reference(0.0, 10.0, 0.5)
    with pytest.raises(ValueError, match="real_width_m"):
        distance_from_width(10.0, -1.0, 1000.0)
    with pytest.raises(ConfigError, match="real_width_m"):
        ClassicalDistanceConfig(real_width_m=0.0)
    with pytest.raises(ConfigError, match="method"):
        ClassicalDistanceConfig.from_dict({"method": "magic"})
    with pytest.raises(ValueError, match="box"):
        distance_from_box((10.0, 0.0, 5.0, 1.0), 0.5, INTR)
