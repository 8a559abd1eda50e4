"""Frozen inference graphs give the eager models' outputs, for any batch size, without warnings."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import torch

from perception.camera_model import Intrinsics
from perception.distance.models import DistanceConfig, DistanceNet
from perception.frozen import freeze_distance, freeze_payload
from perception.inputs import geometry_tensor
from perception.learned import LearnedDistance, LearnedPayload
from perception.payload.models import ClassifierConfig, PayloadNet
from perception.types import Detection, ImagePatch


def _trained_like(net: torch.nn.Module, seed: int = 0) -> torch.nn.Module:
    """Random weights and batch-norm statistics, so that folding batch norm is not a no-op."""
    torch.manual_seed(seed)
    for m in net.modules():
        if isinstance(m, torch.nn.BatchNorm2d):
            m.running_mean.uniform_(-0.5, 0.5)
            m.running_var.uniform_(0.5, 2.0)
            m.weight.data.uniform_(0.5, 1.5)
            m.bias.data.uniform_(-0.2, 0.2)
    return net.eval()


def _boxes(n: int) -> torch.Tensor:
    rng = np.random.default_rng(n)
    boxes = [(x, y, x + w, y + 0.6 * w) for x, y, w in zip(rng.uniform(100, 1700, n), rng.uniform(100, 900, n),
                                                           rng.uniform(4, 120, n), strict=True)]
    return geometry_tensor(boxes, [1104.0] * n, [1920.0] * n, [1080.0] * n)


@pytest.mark.parametrize("classes", [2, 3])
def test_frozen_payload_matches_eager_for_every_batch_size(classes):
    net = _trained_like(PayloadNet(ClassifierConfig(num_classes=classes, input_size=48)))
    fast = freeze_payload(net)
    for n in (1, 2, 7):
        x = torch.rand(n, 3, 48, 48)
        with torch.no_grad():
            expected = net.prob_loaded(x)
        got = fast(x)
        assert got.shape == (n,)
        assert torch.allclose(got, expected, atol=1e-5), (got, expected)


@pytest.mark.parametrize("aim_weight", [0.0, 20.0])
def test_frozen_distance_matches_eager_heads(aim_weight):
    net = _trained_like(DistanceNet(DistanceConfig(aim_weight=aim_weight)))
    fast = freeze_distance(net)
    for n in (1, 5):
        x, g = torch.rand(n, 3, net.cfg.input_size, net.cfg.input_size), _boxes(n)
        with torch.no_grad():
            ref = net.forward_all(x, g)
        mu, log_var, aim = fast(x, g)
        assert torch.allclose(mu, ref.mu, atol=1e-5) and torch.allclose(log_var, ref.log_var, atol=1e-5)
        if aim_weight == 0:
            assert aim is None and ref.aim is None
        else:
            assert aim is not None and torch.allclose(aim, ref.aim, atol=1e-5)


def test_freezing_lets_no_deprecation_or_tracer_warning_out():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        freeze_payload(PayloadNet(ClassifierConfig(input_size=32)).eval())
        freeze_distance(DistanceNet(DistanceConfig()).eval())
    assert [str(w.message) for w in caught if "jit" in str(w.filename) or "trace" in str(w.message).lower()] == []


def test_shipped_models_give_the_same_answer_frozen_and_eager():
    rng = np.random.default_rng(3)
    pixels = rng.integers(0, 255, (120, 160, 3), dtype=np.uint8)
    pixels[50:70, 60:100] = (40, 40, 40)
    det = Detection(box=(960.0, 530.0, 1000.0, 550.0), confidence=1.0, t=0.0)
    patch = ImagePatch(pixels=pixels, x0=900.0, y0=480.0, box=det.box)
    intr = Intrinsics(width=1920, height=1080, fx=1104.0, fy=1104.0, cx=960.0, cy=540.0)
    p_fast, p_eager = LearnedPayload().prob_loaded(patch), LearnedPayload(frozen=False).prob_loaded(patch)
    assert p_fast == pytest.approx(p_eager, abs=1e-5)
    fast, eager = LearnedDistance().estimate_aimed(det, patch, intr), LearnedDistance(frozen=False).estimate_aimed(
        det, patch, intr)
    assert fast[0] == pytest.approx(eager[0], rel=1e-5) and fast[1] == pytest.approx(eager[1], rel=1e-4)
    assert fast[2] == pytest.approx(eager[2], abs=1e-3)
