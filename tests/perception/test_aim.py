"""The aim head: where the target's centre of mass images, learnt beside the range."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from perception.angles import pixel_to_angles
from perception.camera_model import Intrinsics
from perception.checkpoints import load_distance
from perception.data import aim_pixels
from perception.distance.models import N_GEOMETRY, DistanceConfig, DistanceNet
from perception.evaluate_aim import aim_metrics, eval_boxes, predict_aim
from perception.learned import LearnedDistance
from perception.tasks import DistanceTask, aim_offsets
from perception.train import TrainConfig, train
from perception.types import Detection, ImagePatch
from tests.perception.test_learned import _synthetic

INTR = Intrinsics(width=1920, height=1080, fx=1104.0, fy=1104.0, cx=960.0, cy=540.0)  # as _synthetic's rows


def _with_angles(data):
    """Rows of ``_synthetic`` with the camera-frame angles of the dark blob's centre (the 'body');
    a loaded sample's box also covers the payload below it, so its centre is too low."""
    for r in data.rows:
        h = r["box_y1"] - r["box_y0"]
        payload_h = h - 0.5 * (r["box_x1"] - r["box_x0"]) if r["loaded"] else 0.0
        u = 0.5 * (r["box_x0"] + r["box_x1"])
        v = r["box_y0"] + 0.5 * (h - payload_h)
        az, el = pixel_to_angles(u, v, INTR)
        r["azimuth_deg"], r["elevation_deg"] = math.degrees(az), math.degrees(el)
    return data


def test_aim_pixels_invert_the_pinhole_angles_and_name_a_missing_column():
    rng = np.random.default_rng(0)
    uv = np.column_stack([rng.uniform(0, 1920, 50), rng.uniform(0, 1080, 50)])
    rows = []
    for u, v in uv:
        az, el = pixel_to_angles(float(u), float(v), INTR)
        rows.append({"azimuth_deg": math.degrees(az), "elevation_deg": math.degrees(el), "fx": INTR.fx,
                     "image_width": 1920, "image_height": 1080})
    assert np.allclose(aim_pixels(rows), uv, atol=1e-6)
    off = aim_offsets(uv[:2], [(uv[0, 0] - 10, uv[0, 1] - 5, uv[0, 0] + 10, uv[0, 1] + 15),
                              (uv[1, 0], uv[1, 1], uv[1, 0] + 4, uv[1, 1] + 4)])
    assert np.allclose(off.numpy(), [[0.0, -0.25], [-0.5, -0.5]], atol=1e-6)
    with pytest.raises(ValueError, match=r"elevation_deg=None; the aim head needs"):
        aim_pixels([{"sample_id": "x", "azimuth_deg": 1.0, "fx": 1.0, "image_width": 2, "image_height": 2}])


def test_outputs_keep_their_places_with_type_and_aim_heads():
    net = DistanceNet(DistanceConfig(input_size=32, type_weight=0.5, aim_weight=5.0))
    out = net.forward_all(torch.rand(3, 3, 32, 32), torch.rand(3, N_GEOMETRY))
    assert out.types is not None and out.types.shape == (3, 5)
    assert out.aim is not None and out.aim.shape == (3, 2)
    assert net.has_aim and not DistanceNet(DistanceConfig(input_size=32)).has_aim
    plain = DistanceNet(DistanceConfig(input_size=32))
    assert plain.forward_all(torch.rand(1, 3, 32, 32), torch.rand(1, N_GEOMETRY)).aim is None
    with pytest.raises(ValueError, match="aim_weight"):
        DistanceConfig(aim_weight=-1.0)


def test_aim_head_learns_the_offset_the_box_centre_misses_and_round_trips(tmp_path):
    torch.manual_seed(0)
    data = _with_angles(_synthetic(n_seq=40))
    arch = DistanceConfig(input_size=32, aim_weight=20.0)
    b = DistanceTask(data, arch).batch(np.arange(8), None, None)
    loaded = np.array([data.rows[i]["loaded"] for i in range(8)], dtype=bool)
    assert np.all(b["aim"][~loaded].numpy() == pytest.approx(0.0, abs=1e-6))
    assert np.all(b["aim"][loaded, 1].numpy() < -0.1)  # the body is above the centre of a loaded box
    # 30 epochs: at 12 the 160-sample toy set leaves the aim head half-trained for some initialisations
    model, s = train(DistanceTask(data, arch), TrainConfig(epochs=30, batch_size=16, seed=0, threads=1),
                     tmp_path / "d.pt", {}, arch_config=arch.to_dict(), progress=False)
    assert s["history"][-1]["train_loss"] < s["history"][0]["train_loss"]
    boxes = eval_boxes(data, None)
    m = aim_metrics(predict_aim(model, data, boxes), boxes, data)
    assert m["centre_bias_px_v"] > 1.0  # the box centre is low on average ...
    assert m["aim_rmse_px_v"] < 0.5 * m["centre_rmse_px_v"]  # ... the aim head mostly corrects it
    assert set(m["by_payload"]) == {"attached", "none"}
    jittered = eval_boxes(data, 0)
    assert jittered != boxes and eval_boxes(data, 0) == jittered  # seeded detector-like jitter

    back = load_distance(tmp_path / "d.pt")
    assert back.has_aim and back.cfg == arch
    est = LearnedDistance(tmp_path / "d.pt")
    i = int(np.flatnonzero([r["loaded"] for r in data.rows])[0])
    r = data.rows[i]
    box = (r["box_x0"], r["box_y0"], r["box_x1"], r["box_y1"])
    det = Detection(box, 0.9, 0.0)
    rng_m, sigma_m, (u, v) = est.estimate_aimed(det, ImagePatch(data.images[i], r["crop_x0"], r["crop_y0"], box),
                                                INTR)
    assert (rng_m, sigma_m) == est.estimate(det, ImagePatch(data.images[i], r["crop_x0"], r["crop_y0"], box), INTR)
    assert v < det.center[1] - 1.0  # aimed above the box centre, at the body
    with pytest.raises(ValueError, match="no aim head"):
        predict_aim(DistanceNet(DistanceConfig(input_size=32)), data, boxes)
