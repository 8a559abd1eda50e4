"""The pixel_scale input: the regressor reads the crop's pixels per radian only when built with it,
an older net gains the input without changing what it computes, and the CLI fine-tunes into it."""

from __future__ import annotations

import math

import pytest
import torch

from cuav_env.dataset.config import DatasetConfig
from cuav_env.dataset.generator import generate
from perception.checkpoints import checkpoint_meta, load_distance
from perception.distance.models import (
    GEOMETRY_COLUMNS,
    PIXEL_SCALE_COLUMN,
    DistanceConfig,
    DistanceNet,
    geometry_features,
)

CFG = DistanceConfig(input_size=32)


def _inputs(n: int = 4) -> tuple[torch.Tensor, torch.Tensor]:
    torch.manual_seed(0)
    boxes = torch.tensor([[900.0, 500.0, 930.0, 515.0]] * n)
    f = torch.full((n,), 1104.0)
    g = geometry_features(boxes, f, torch.full((n,), 960.0), torch.full((n,), 540.0))
    return torch.rand(n, 3, 32, 32), g


def _responsive(net: DistanceNet) -> DistanceNet:
    for p in net.geometry.parameters():  # an untrained net barely responds to one input: make it
        p.data.normal_(0.0, 0.5)
    return net.eval()


def test_only_a_pixel_scale_net_reads_the_crops_pixels_per_radian():
    x, g = _inputs()
    assert g.shape[1] == GEOMETRY_COLUMNS
    blurred = g.clone()
    blurred[:, PIXEL_SCALE_COLUMN] += math.log(0.5)  # the same box from a camera with half the pixels
    plain = _responsive(DistanceNet(CFG))
    aware = _responsive(DistanceNet(DistanceConfig(input_size=32, pixel_scale=True)))
    with torch.no_grad():
        assert torch.equal(plain(x, g)[0], plain(x, blurred)[0])
        assert not torch.allclose(aware(x, g)[0], aware(x, blurred)[0])
    assert aware.geometry[0].in_features == plain.geometry[0].in_features + 1


def test_an_older_net_gains_the_input_with_zero_weights_and_computes_what_it_did():
    x, g = _inputs()
    plain = _responsive(DistanceNet(CFG))
    widened = DistanceNet(DistanceConfig(input_size=32, pixel_scale=True))
    widened.load_state_dict(DistanceNet.add_pixel_scale_input(plain.state_dict()))
    widened.eval()
    blurred = g.clone()
    blurred[:, PIXEL_SCALE_COLUMN] -= 1.0
    with torch.no_grad():
        for geom in (g, blurred):
            torch.testing.assert_close(widened.forward_all(x, geom).mu, plain.forward_all(x, g).mu)
    with pytest.raises(RuntimeError):  # without the widening the shapes do not fit
        widened.load_state_dict(plain.state_dict())


def test_cuav_train_distance_pixel_scale_fine_tunes_a_plain_checkpoint(tmp_path, capsys):
    from cuav_cli.main import main

    data = tmp_path / "ds"
    generate(DatasetConfig.from_dict({"frames": 48, "sequence_length": 2, "seed": 71, "weathers": ["sunny"],
                                      "worlds": ["flat"]}), data, progress=False)
    base = ["train", "distance", "--data", str(data), "--epochs", "1", "--input-size", "32", "--batch-size", "16"]
    start, tuned = tmp_path / "start.pt", tmp_path / "tuned.pt"
    assert main([*base, "--out", str(start)]) == 0
    assert main([*base, "--out", str(tuned), "--init", str(start), "--pixel-scale", "--rescale-p", "0.5",
                 "--lr", "1e-9"]) == 0
    before, after = load_distance(start), load_distance(tuned)
    assert not before.cfg.pixel_scale and after.cfg.pixel_scale
    w0, w1 = before.state_dict()["geometry.0.weight"], after.state_dict()["geometry.0.weight"]
    assert w1.shape == (w0.shape[0], w0.shape[1] + 1)
    torch.testing.assert_close(w1[:, :-1], w0, atol=1e-5, rtol=0)  # lr 1e-9: the old weights carried over
    assert checkpoint_meta(tuned, "distance")["init"]["weights"] == str(start)
    # a real mismatch is still named, and pixel_scale is refused where it means nothing
    assert main([*base, "--out", str(tmp_path / "x.pt"), "--init", str(start), "--pixel-scale", "--width", "16"]) != 0
    assert "requested" in capsys.readouterr().err and not (tmp_path / "x.pt").exists()
    assert main([*base, "--out", str(tmp_path / "x.pt"), "--pixel-scale", "--arch", "published"]) != 0
    assert "pixel_scale" in capsys.readouterr().err and not (tmp_path / "x.pt").exists()


def test_the_frozen_graph_reads_the_same_columns():
    from perception.frozen import freeze_distance

    x, g = _inputs(2)
    g[1, PIXEL_SCALE_COLUMN] -= 0.4
    aware = _responsive(DistanceNet(DistanceConfig(input_size=32, pixel_scale=True)))
    mu, log_var, _ = freeze_distance(aware)(x, g)
    with torch.no_grad():
        eager = aware.forward_all(x, g)
    torch.testing.assert_close(mu, eager.mu, atol=1e-5, rtol=0)
    torch.testing.assert_close(log_var, eager.log_var, atol=1e-5, rtol=0)
