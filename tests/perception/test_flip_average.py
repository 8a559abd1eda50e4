"""Test-time flip averaging of the payload classifier (``ClassifierConfig.flip_average``)."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from perception.checkpoints import checkpoint_meta, load_payload, save_checkpoint
from perception.frozen import freeze_payload
from perception.payload.models import ClassifierConfig, PayloadNet
from tests.script_module import load_script

set_flip = load_script("set_flip_average")
CFG = ClassifierConfig(num_classes=3, input_size=32)


def _net(flip: bool) -> PayloadNet:
    torch.manual_seed(0)
    net = PayloadNet(dataclasses.replace(CFG, flip_average=flip))
    for m in net.modules():  # statistics that let the logits differ between an image and its mirror
        if isinstance(m, torch.nn.BatchNorm2d):
            m.running_var.uniform_(0.01, 0.02)
    net.temperature.fill_(1e-3)
    return net.eval()


def test_probabilities_are_the_mean_over_the_image_and_its_mirror():
    plain, averaged = _net(False), _net(True)
    averaged.load_state_dict(plain.state_dict())
    x = torch.rand(5, 3, 32, 32)
    mirror = torch.flip(x, dims=[3])
    with torch.no_grad():
        one, other = plain.probabilities(x), plain.probabilities(mirror)
        assert (one - other).abs().max() > 1e-3  # the two views disagree, so the mean is not trivial
        torch.testing.assert_close(averaged.probabilities(x), 0.5 * (one + other))
        torch.testing.assert_close(averaged.probabilities(mirror), averaged.probabilities(x))
        torch.testing.assert_close(averaged.prob_loaded(x), 0.5 * (one + other)[:, 1:].sum(1))


def test_frozen_graph_averages_for_every_batch_size():
    net = _net(True)
    fast = freeze_payload(net)
    for n in (1, 2, 7):
        x = torch.rand(n, 3, 32, 32)
        with torch.no_grad():
            expected = net.prob_loaded(x)
        assert torch.allclose(fast(x), expected, atol=1e-5)


def test_set_flip_average_rewrites_only_the_flag(tmp_path, capsys):
    src, dst, back = tmp_path / "plain.pt", tmp_path / "flip.pt", tmp_path / "back.pt"
    save_checkpoint(src, "payload", _net(False), CFG.to_dict(), {"command": "train"})
    assert set_flip.main([str(src), "--out", str(dst)]) == 0 and "flip_average on" in capsys.readouterr().out
    flipped = load_payload(dst)
    assert flipped.cfg.flip_average and dataclasses.replace(flipped.cfg, flip_average=False) == CFG
    for key, value in load_payload(src).state_dict().items():
        assert torch.equal(flipped.state_dict()[key], value)
    meta = checkpoint_meta(dst, "payload")
    assert meta["command"] == "train" and meta["flip_average"]["on"] is True
    assert "set_flip_average.py" in meta["flip_average"]["command"]
    assert load_payload(dst, expect=CFG).cfg.flip_average  # how weights are read is not their architecture
    assert set_flip.main([str(dst), "--out", str(back), "--off"]) == 0
    assert not load_payload(back).cfg.flip_average
    with pytest.raises(SystemExit):
        set_flip.main([str(tmp_path / "missing.pt"), "--out", str(back)])
    assert "does not exist" in capsys.readouterr().err
