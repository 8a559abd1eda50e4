"""The int8 payload classifier: conversion, checkpoint round trip, frozen graph, errors."""

from __future__ import annotations

import pytest
import torch

from perception.checkpoints import load_payload, save_checkpoint, store_float16
from perception.frozen import freeze_payload
from perception.payload.models import ClassifierConfig, PayloadNet
from perception.payload.quantized import engine_available, use_engine
from perception.validation import ConfigError

needs_x86 = pytest.mark.skipif(not engine_available("x86"), reason="this torch build has no x86 quantized engine")

CFG = ClassifierConfig(backbone="mobilenet_v3_large", num_classes=3, input_size=32)
INT8 = ClassifierConfig(backbone="mobilenet_v3_large", num_classes=3, input_size=32, quantize="x86")


def _trained_like(net: PayloadNet) -> PayloadNet:
    """Batch-norm statistics of the images it will see, as training leaves them (with the
    initial statistics activations grow layer by layer, which no trained net does)."""
    torch.manual_seed(0)
    for m in net.modules():
        if isinstance(m, torch.nn.BatchNorm2d):
            m.momentum = None  # a plain average over the passes below
    net.train()
    with torch.no_grad():
        for _ in range(4):
            net(torch.rand(32, 3, 32, 32))
    return net.eval()


def _int8_from(float_net: PayloadNet, calibration: torch.Tensor) -> PayloadNet:
    """``float_net``'s weights through fake quantization (observers calibrated on ``calibration``) to int8."""
    net = PayloadNet(INT8)
    net.load_state_dict(float_net.state_dict())  # the quantizable backbone has the plain one's names
    net.prepare_qat().eval()  # eval: batch norm keeps its statistics, the observers still record
    with torch.no_grad():
        net(calibration)
    return net.convert_int8()


@pytest.fixture(scope="module")
def pair():
    float_net = _trained_like(PayloadNet(CFG))
    torch.manual_seed(1)
    return float_net, _int8_from(float_net, torch.rand(64, 3, 32, 32))


@needs_x86
def test_conversion_leaves_only_int8_convolutions_and_linear_layers(pair):
    # how closely int8 follows float is measured on the trained classifier (the card's float / int8
    # comparison): an untrained net's logits barely vary between images, below int8's rounding
    _, int8_net = pair
    kinds = {type(m) for m in int8_net.backbone.modules()}
    assert torch.nn.Conv2d not in kinds and torch.nn.Linear not in kinds
    assert any(issubclass(k, torch.ao.nn.quantized.Conv2d) for k in kinds)
    assert any(issubclass(k, torch.ao.nn.quantized.Linear) for k in kinds)
    assert any(v.dtype == torch.qint8 for v in int8_net.state_dict().values() if isinstance(v, torch.Tensor))
    with torch.no_grad():
        p = int8_net.probabilities(torch.rand(4, 3, 32, 32))
    assert torch.allclose(p.sum(1), torch.ones(4), atol=1e-5) and bool((p >= 0).all())


@needs_x86
def test_int8_checkpoint_round_trip_and_frozen_graph(pair, tmp_path):
    _, int8_net = pair
    path = tmp_path / "int8.pt"
    save_checkpoint(path, "payload", int8_net, INT8.to_dict(), {"command": "test"})
    loaded = load_payload(path)  # weights_only=True inside
    assert loaded.cfg == INT8
    x = torch.rand(5, 3, 32, 32)
    with torch.no_grad():
        expected = int8_net.prob_loaded(x)
        assert torch.equal(loaded.prob_loaded(x), expected)
    assert torch.allclose(freeze_payload(loaded)(x), expected, atol=1e-6)
    float_file = tmp_path / "float.pt"
    save_checkpoint(float_file, "payload", pair[0], CFG.to_dict(), {"command": "test"})
    assert path.stat().st_size < 0.4 * float_file.stat().st_size
    with pytest.raises(ValueError, match="int8 classifier"):
        store_float16(path, tmp_path / "half.pt", "payload")
    with pytest.raises(ValueError, match=r"int8 \(x86\); the requested architecture is mobilenet_v3_large at 32 px "
                                         r"with 3 classes$"):
        load_payload(path, expect=CFG)


def test_quantize_needs_a_quantizable_backbone_and_a_known_engine():
    with pytest.raises(ConfigError, match="quantize: 'x86' needs a backbone torchvision can quantize"):
        ClassifierConfig(backbone="mobilenet_v3_small", quantize="x86")
    with pytest.raises(ConfigError, match="quantize"):
        ClassifierConfig(backbone="mobilenet_v3_large", quantize="fbgemm")
    with pytest.raises(ValueError, match="quantize: 'fbgemm' is not available"):
        use_engine("fbgemm")
    assert ClassifierConfig().quantize == "none"  # older checkpoints, without the field, stay float
    assert set(PayloadNet(CFG).state_dict()) == set(PayloadNet(ClassifierConfig(**{**INT8.to_dict()})).state_dict())


@needs_x86
def test_shipped_default_is_int8_where_the_engine_exists_and_float_elsewhere(monkeypatch):
    import perception.learned as learned

    assert learned.default_payload() == learned.DEFAULT_PAYLOAD
    assert load_payload(learned.DEFAULT_PAYLOAD).cfg.quantize == "x86"
    float_net = load_payload(learned.FLOAT_PAYLOAD)
    shipped = load_payload(learned.DEFAULT_PAYLOAD).cfg
    assert shipped.flip_average and not float_net.cfg.flip_average  # the float file is kept as it was shipped
    same_in_float = ClassifierConfig.from_dict({**shipped.to_dict(), "quantize": "none", "flip_average": False})
    assert float_net.cfg == same_in_float  # the same classifier, in float
    monkeypatch.setattr(learned, "engine_available", lambda engine: False)
    with pytest.warns(UserWarning, match="needs torch's 'x86' quantized engine"):
        assert learned.default_payload() == learned.FLOAT_PAYLOAD
