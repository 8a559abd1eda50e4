"""Float16 storage of a checkpoint: half the file, float32 network, nearly the same outputs."""

from __future__ import annotations

import pytest
import torch

from perception.checkpoints import checkpoint_meta, load_distance, load_payload, save_checkpoint, store_float16
from perception.distance.models import DistanceConfig, DistanceNet
from perception.payload.models import ClassifierConfig, PayloadNet
from tests.script_module import load_script


def _payload(tmp_path):
    torch.manual_seed(0)
    cfg = ClassifierConfig(input_size=32, num_classes=3)
    net = PayloadNet(cfg).eval()
    for m in net.modules():  # an untrained net's logits are ~1e-10: smaller variances let rounding show
        if isinstance(m, torch.nn.BatchNorm2d):
            m.running_var.fill_(0.14)
    net.temperature.fill_(0.01)
    path = tmp_path / "p32.pt"
    save_checkpoint(path, "payload", net, cfg.to_dict(), {"command": "test"})
    return net, path


def test_float16_copy_is_half_the_size_and_loads_as_float32(tmp_path):
    net, src = _payload(tmp_path)
    dst = tmp_path / "p16.pt"
    meta = store_float16(src, dst, "payload")
    assert meta["command"] == "test" and meta["storage"].startswith("float16")
    assert checkpoint_meta(dst, "payload")["storage"] == meta["storage"]
    assert dst.stat().st_size < 0.6 * src.stat().st_size
    loaded = load_payload(dst)
    assert all(p.dtype == torch.float32 for p in loaded.parameters())
    x = torch.rand(16, 3, 32, 32)
    with torch.no_grad():
        shift = (loaded.prob_loaded(x) - net.prob_loaded(x)).abs().max()
    assert 0 < shift < 5e-3  # rounded, not copied unchanged, and not broken


def test_float16_refuses_a_second_conversion_and_the_wrong_kind(tmp_path):
    _, src = _payload(tmp_path)
    with pytest.raises(ValueError, match="holds a 'payload' model; expected a 'distance' model"):
        store_float16(src, tmp_path / "x.pt", "distance")
    store_float16(src, tmp_path / "p16.pt", "payload")
    with pytest.raises(ValueError, match="already stored as float16"):
        store_float16(tmp_path / "p16.pt", tmp_path / "p16b.pt", "payload")


def test_script_converts_a_distance_checkpoint_and_reports_the_shift(tmp_path, capsys):
    cfg = DistanceConfig()
    src, dst = tmp_path / "d.pt", tmp_path / "d16.pt"
    save_checkpoint(src, "distance", DistanceNet(cfg).eval(), cfg.to_dict(), {})
    assert load_script("store_float16").main([str(src), str(dst), "--kind", "distance"]) == 0
    out = capsys.readouterr().out
    assert "largest change of log-range" in out and load_distance(dst).cfg == cfg
