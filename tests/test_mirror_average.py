"""Test-time mirror ranging (``forward_distance(mirrored=True)``, ``scripts/mirror_average.py``): the
same as ranging the mirrored scene, and the script's averages and pooled figures add up."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from perception.data import CropSet
from perception.distance.models import DistanceConfig, DistanceNet
from perception.evaluate import forward_distance
from tests.perception.test_learned import _synthetic
from tests.script_module import load_script

mirror = load_script("mirror_average")


def _mirrored_scenes(data: CropSet) -> CropSet:
    """Every crop mirrored left-right and its boxes mirrored about the image centre."""
    rows, images = [], []
    for r, img in zip(data.rows, data.images, strict=True):
        w, crop_w = r["image_width"], img.shape[1]
        rows.append({**r, "box_x0": w - r["box_x1"], "box_x1": w - r["box_x0"], "crop_x0": w - (r["crop_x0"] + crop_w)})
        images.append(np.ascontiguousarray(img[:, ::-1]))
    return CropSet(data.root, rows, images)


def test_mirrored_ranging_is_ranging_the_mirrored_scene():
    data = _synthetic(n_seq=4, per_seq=2)
    for img in data.images:  # not symmetric, or the test could not tell the two apart
        img[:, : img.shape[1] // 3] //= 2
    torch.manual_seed(0)
    net = DistanceNet(DistanceConfig(input_size=32, aim_weight=20.0)).eval()
    d, sigma, aim = forward_distance(net, data, mirrored=True)
    d_ref, sigma_ref, aim_ref = forward_distance(net, _mirrored_scenes(data))
    assert np.allclose(d, d_ref, rtol=1e-5) and np.allclose(sigma, sigma_ref, rtol=1e-5)
    # the aim point comes back into the frame as it is: the mirrored scene's aim, mirrored back
    assert np.allclose(aim[:, 0], 1920 - aim_ref[:, 0], atol=1e-3) and np.allclose(aim[:, 1], aim_ref[:, 1], atol=1e-3)
    plain, _, _ = forward_distance(net, data)
    assert not np.allclose(plain, d)


def test_compare_averages_the_two_views_in_log_range():
    data = _synthetic(n_seq=6, per_seq=2)
    true = np.array([r["distance_m"] for r in data.rows])
    width = data.box_width()
    out = mirror.compare(true * 1.2, true / 1.2, true, width, data)
    assert out["averaged"]["rmse_m"] == pytest.approx(0.0, abs=1e-9)  # opposite errors cancel
    assert (width >= 12).any() and (width < 12).any()
    assert out["plain"]["rel_rmse_ge12px"] == pytest.approx(0.2)
    assert out["mirrored"]["rel_rmse_lt12px"] == pytest.approx(1 - 1 / 1.2)
    assert out["n_ge12px"] == int((width >= 12).sum())
    assert out["log_error_correlation"]["ge12px"] is None  # a constant error has no correlation


def test_the_script_writes_per_set_and_pooled_figures(tmp_path, capsys, monkeypatch):
    data = _synthetic(n_seq=4, per_seq=2)
    torch.manual_seed(0)
    net = DistanceNet(DistanceConfig(input_size=32)).eval()
    monkeypatch.setattr(mirror, "load_crops", lambda folder: data)
    monkeypatch.setattr(mirror, "load_distance", lambda path: net)
    out = tmp_path / "mirror.json"
    assert mirror.main(["--data", "a", "b", "--json", str(out)]) == 0
    result = json.loads(out.read_text())
    assert result["sets"]["a"]["n_ge12px"] > 0
    assert set(result["sets"]) == {"a", "b"} and result["command"].startswith("python scripts/mirror_average.py")
    # two copies of one set pool to that set's figure
    one = result["sets"]["a"]["averaged"]["rel_rmse_ge12px"]
    assert result["pooled_rel_rmse_ge12px"]["averaged"] == pytest.approx(one)
    assert "pooled at >= 12 px" in capsys.readouterr().out
