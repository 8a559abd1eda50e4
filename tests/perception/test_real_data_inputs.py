"""The perception package used on a real camera's data, without the simulator: what a user hands the
learned models, the tracker and the geodetic conversions is checked, and a detection gives the same
answer however much of the frame comes with it."""

from __future__ import annotations

import csv
import json
import math

import cv2
import numpy as np
import pytest

from perception.camera_model import Intrinsics
from perception.distance.classical import distance_from_width
from perception.geometry import GeodeticOrigin, Mount
from perception.geometry.geodetic import geodetic_to_enu
from perception.inputs import geometry_tensor
from perception.learned import LearnedDistance, LearnedPayload, patch_from_frame
from perception.pipeline import NavSample, Perception
from perception.tracking import PositionMeasurement, TrackManager
from perception.types import Detection, ImagePatch

BOX = (600.0, 340.0, 640.0, 362.0)


@pytest.fixture(scope="module")
def frame() -> np.ndarray:
    """A 1280 x 720 RGB frame: a textured sky with a dark drone-like blob in the box."""
    rng = np.random.default_rng(0)
    img = np.clip(rng.normal(170, 12, (720, 1280, 3)), 0, 255).astype(np.uint8)
    cv2.rectangle(img, (604, 345), (636, 356), (40, 40, 45), -1)
    cv2.rectangle(img, (614, 356), (626, 361), (230, 120, 20), -1)
    return img


@pytest.fixture(scope="module")
def models() -> tuple[LearnedPayload, LearnedDistance]:
    return LearnedPayload(), LearnedDistance(None)  # None: the shipped weights, for both


@pytest.mark.parametrize(("pixels", "message"), [
    (lambda f: f.astype(np.float32) / 255, "patch.pixels: dtype float32 is not allowed; expected uint8"),
    (lambda f: f.astype(np.uint16) * 256, "patch.pixels: dtype uint16 is not allowed"),
    (lambda f: f[..., 0], r"patch.pixels: shape \(\d+, \d+\) is not allowed; expected \(H, W, 3\)"),
    (lambda f: np.dstack([f, f[..., :1]]), r"shape \(\d+, \d+, 4\) is not allowed"),
    (lambda f: f[:0], r"shape \(0, \d+, 3\) is not allowed"),
    (lambda f: f.tolist(), "patch.pixels: list is not allowed; expected a numpy uint8 array"),
])
def test_a_patch_is_rgb_uint8_with_a_size(frame, pixels, message):
    region = frame[300:400, 560:680]
    with pytest.raises(ValueError, match=message):
        ImagePatch(pixels(region), 560.0, 300.0, BOX)


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"box": (600.0, 340.0, 600.0, 362.0)}, r"patch.box: .* expected x0 < x1 and y0 < y1"),
    ({"box": (640.0, 340.0, 600.0, 362.0)}, r"expected x0 < x1 and y0 < y1"),
    ({"box": (600.0, math.nan, 640.0, 362.0)}, "patch.box: .* expected four finite numbers"),
    ({"box": (600.0, 340.0, math.inf, 362.0)}, "expected four finite numbers"),
    ({"box": (2000.0, 2000.0, 2040.0, 2022.0)}, "patch.box: .* lies outside the region the patch covers"),
    ({"x0": math.nan}, "patch.x0: nan is not allowed"),
])
def test_a_patch_box_is_a_real_box_inside_the_patch(frame, kwargs, message):
    args = {"pixels": frame[300:400, 560:680], "x0": 560.0, "y0": 300.0, "box": BOX, **kwargs}
    with pytest.raises(ValueError, match=message):
        ImagePatch(**args)


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"confidence": math.nan}, r"detection.confidence: nan is not allowed; expected a number in \[0, 1\]"),
    ({"confidence": 5.0}, "detection.confidence: 5.0 is not allowed"),
    ({"box": None}, "detection.box: None is not allowed"),
    ({"box": (10.0, 10.0, 10.0, 20.0)}, "detection.box: .* expected x0 < x1"),
    ({"t": math.inf}, "detection.t: inf is not allowed"),
])
def test_a_detection_is_checked_when_it_is_made(kwargs, message):
    with pytest.raises(ValueError, match=message):
        Detection(**{"box": BOX, "confidence": 0.9, "t": 0.0, **kwargs})


def test_numpy_numbers_are_numbers():
    det = Detection(np.array(BOX, dtype=np.float32), np.float32(0.9), np.float64(1.0))
    assert det.box == BOX and isinstance(det.box[0], float)
    intr = Intrinsics(width=np.int64(1280), height=np.int64(720), fx=np.float32(1000.0), fy=1000.0, cx=640.0, cy=360.0)
    assert type(intr.width) is int and type(intr.fx) is float
    assert distance_from_width(np.int64(40), 0.5, 1000.0) == pytest.approx(12.5)
    assert GeodeticOrigin(lat_deg=np.float32(51.5)).lat_deg == pytest.approx(51.5)
    assert PositionMeasurement(np.int64(1), [1.0, 2.0, 3.0], np.eye(3)).t == 1


def test_patch_from_frame_clips_to_the_frame(frame):
    p = patch_from_frame(frame, BOX)
    assert (p.x0, p.y0) == (579.0, 310.0) and p.pixels.shape == (82, 82, 3) and p.box == BOX
    corner = patch_from_frame(frame, (2.0, 3.0, 22.0, 12.0))  # the region starts left of and above the frame
    assert (corner.x0, corner.y0) == (0.0, 0.0) and corner.pixels.shape == (29, 33, 3)
    edge = patch_from_frame(frame, (0.0, 300.0, 30.0, 313.0))
    assert edge.x0 == 0.0 and edge.pixels.shape[1] > 0
    with pytest.raises(ValueError, match="frame: shape"):
        patch_from_frame(frame[..., 0], BOX)
    with pytest.raises(ValueError, match="box: .* expected x0 < x1"):
        patch_from_frame(frame, (5.0, 5.0, 5.0, 9.0))


@pytest.mark.parametrize("hfov", [82.0, 30.0])  # 30 deg: fx above the training camera's, so the crop is resampled
def test_a_detection_gets_the_same_answers_whatever_margin_its_patch_has(frame, models, hfov):
    payload, distance = models
    intr = Intrinsics.from_hfov(1280, 720, hfov)
    det = Detection(BOX, 0.9, 0.0)
    answers = set()
    for patch in (patch_from_frame(frame, BOX), ImagePatch(frame, 0.0, 0.0, BOX),
                  ImagePatch(frame[301:401, 557:700], 557.0, 301.0, BOX)):
        answers.add((payload.prob_loaded(patch), distance.estimate(det, patch, intr)))
    assert len(answers) == 1


def test_the_range_is_for_the_patch_of_the_same_detection(frame, models):
    _, distance = models
    intr = Intrinsics.from_hfov(1280, 720, 60.0)
    other = Detection((700.0, 340.0, 740.0, 362.0), 0.9, 0.0)
    with pytest.raises(ValueError, match=r"crop.box: .* it must be the detection's box"):
        distance.estimate(other, patch_from_frame(frame, BOX), intr)
    with pytest.raises(ValueError, match="crop: NoneType is not allowed; expected an ImagePatch"):
        distance.estimate(Detection(BOX, 0.9, 0.0), None, intr)


def test_model_options_are_checked():
    with pytest.raises(ValueError, match="threads: 0 is out of range"):
        LearnedPayload(threads=0)
    with pytest.raises(ValueError, match="threads: 1.5 is not an integer"):
        LearnedDistance(threads=1.5)


def test_an_off_centre_principal_point_moves_the_image_border_features():
    box = [(1260.0, 300.0, 1270.0, 310.0)]  # 10 px from the right edge of a 1280 px image
    centred = geometry_tensor(box, [1000.0], [1280.0], [720.0])
    off = geometry_tensor(box, [1000.0], [1280.0], [720.0], cx=[600.0], cy=[360.0])
    assert float(centred[0, 5]) == pytest.approx(1.0)  # gap in box widths, capped at 1
    assert float(off[0, 5]) == pytest.approx(1.0)  # before: the border taken at 2 cx = 1200 px, a gap of 0
    assert float(off[0, 3]) == pytest.approx((1265.0 - 600.0) / 1000.0)  # the offset from the real cx
    near = [(1270.0, 300.0, 1278.0, 310.0)]
    assert float(geometry_tensor(near, [1000.0], [1280.0], [720.0], cx=[600.0], cy=[360.0])[0, 5]) == \
        pytest.approx(2.0 / 8.0)


def test_the_tracker_refuses_a_time_that_is_not_a_time():
    tm = TrackManager()
    for k in range(5):
        tm.step(0.1 * k, [PositionMeasurement(0.1 * k, [10.0 + 0.1 * k, 0.0, 30.0], np.eye(3) * 0.25)])
    n = len(tm.tracks)
    for bad in (math.nan, math.inf, None, "1.0"):
        with pytest.raises(ValueError, match="t: .* is not allowed; expected a finite scan time"):
            tm.step(bad, [])
    with pytest.raises(ValueError, match=r"measurements: None is not allowed; pass \[\]"):
        tm.step(1.0, None)
    assert len(tm.tracks) == n  # nothing was dropped by the refused scans


def test_the_pipeline_refuses_a_bad_time_and_missing_detections():
    per = Perception()
    nav = NavSample(0.0, np.zeros(3), 0.0, 0.0, 0.0)
    intr = Intrinsics.from_hfov(1280, 720, 60.0)
    with pytest.raises(ValueError, match="t: nan is not allowed"):
        per.update(math.nan, [], nav, intr, Mount())
    with pytest.raises(ValueError, match=r"detections: None is not allowed; pass \[\]"):
        per.update(0.0, None, nav, intr, Mount())


def test_geodetic_inputs_are_checked():
    origin = GeodeticOrigin()
    with pytest.raises(ValueError, match=r"lat_deg: 100.0 is not allowed; expected numbers in \[-90, 90\]"):
        geodetic_to_enu(100.0, 8.5, 500.0, origin)
    with pytest.raises(ValueError, match="alt_m: nan is not allowed; expected finite numbers"):
        geodetic_to_enu([47.4, 47.5], [8.5, 8.5], [500.0, math.nan], origin)
    assert np.allclose(geodetic_to_enu(origin.lat_deg, origin.lon_deg, origin.alt_m, origin), 0.0, atol=1e-6)


def test_evaluating_real_crops_without_angle_columns_leaves_the_aim_figures_out(tmp_path, frame):
    from cuav_cli.main import main
    from perception.data import REQUIRED

    folder = tmp_path / "real"
    (folder / "crops").mkdir(parents=True)
    rows = []
    for k in range(6):
        box = (600.0 + 8 * k, 340.0, 640.0 + 8 * k, 362.0)
        p = patch_from_frame(frame, box)
        cv2.imwrite(str(folder / "crops" / f"s{k}.png"), cv2.cvtColor(p.pixels, cv2.COLOR_RGB2BGR))
        rows.append({"sample_id": f"s{k}", "sequence": str(k // 2), "crop_file": f"crops/s{k}.png",
                     "box_x0": box[0], "box_y0": box[1], "box_x1": box[2], "box_y1": box[3], "crop_x0": int(p.x0),
                     "crop_y0": int(p.y0), "loaded": k % 2, "payload": "hanging" if k % 2 else "none",
                     "distance_m": 20.0 + k, "model": "phantom", "image_width": 1280, "image_height": 720,
                     "fx": 1108.5})
    with open(folder / "manifest.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(REQUIRED))
        w.writeheader()
        w.writerows(rows)
    report = tmp_path / "e.json"
    assert main(["evaluate", "perception", "--data", str(folder), "--json", str(report), "--out",
                 str(tmp_path / "figs"), "--baseline", "none"]) == 0
    result = json.loads(report.read_text())
    assert "azimuth_deg" in result["distance"]["aim"]["skipped"] and result["samples"] == 6
    assert math.isfinite(result["distance"]["rmse_m"])
