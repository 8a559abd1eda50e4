"""The payload classifier's optional drone-type head (``ClassifierConfig.type_weight``)."""

import numpy as np
import pytest
import torch

from perception.checkpoints import load_payload, save_checkpoint
from perception.payload.models import ClassifierConfig, PayloadNet, add_type_outputs
from perception.payload.quantized import engine_available
from perception.tasks import PayloadTask
from perception.types import DRONE_TYPES


def _cfg(**kw) -> ClassifierConfig:
    return ClassifierConfig(num_classes=3, input_size=32, **kw)


def test_a_type_head_adds_type_logits_and_leaves_the_payload_outputs_three_way():
    torch.manual_seed(0)
    net = PayloadNet(_cfg(type_weight=0.5)).eval()
    x = torch.rand(4, 3, 32, 32)
    logits, types = net.forward_all(x)
    assert logits.shape == (4, 3) and types is not None and types.shape == (4, len(DRONE_TYPES))
    assert torch.equal(net(x), logits)
    torch.testing.assert_close(net.probabilities(x).sum(dim=1), torch.ones(4))
    plain = PayloadNet(_cfg()).eval()
    assert plain.forward_all(x)[1] is None and plain(x).shape == (4, 3)
    assert _cfg().n_types == 0 and _cfg(type_weight=0.5).n_types == len(DRONE_TYPES)


def test_the_loss_adds_the_weighted_type_cross_entropy_and_skips_unknown_types():
    torch.manual_seed(1)
    cfg = _cfg(type_weight=0.7)
    task, net = PayloadTask(None, cfg), PayloadNet(cfg).eval()  # type: ignore[arg-type]  # eval: no dropout draw
    x, y = torch.rand(6, 3, 32, 32), torch.tensor([0, 1, 2, 0, 1, 2])
    kind = torch.tensor([0, 1, 2, 3, 4, 2])
    logits, types = net.forward_all(x)
    ce = torch.nn.functional.cross_entropy
    expected = ce(logits, y) + 0.7 * ce(types, kind)
    torch.testing.assert_close(task.loss(net, {"x": x, "y": y, "type": kind}), expected)
    unknown = torch.full((6,), -100)
    torch.testing.assert_close(task.loss(net, {"x": x, "y": y, "type": unknown}), ce(logits, y))
    # mixup mixes the type targets by the same lambda; a sample of unknown type adds nothing
    mixed = task.mix({"x": x, "y": y, "type": torch.tensor([0, 1, -100, 3, 4, 2])}, np.random.default_rng(2), 0.4)
    assert mixed["type"].shape == (6, len(DRONE_TYPES)) and float(mixed["type"].sum()) == pytest.approx(5.0)
    assert torch.isfinite(task.loss(net, mixed))


def test_batches_carry_the_type_only_with_a_head():
    class Rows:  # what a payload batch reads of a crop set
        rows = [{"model": "inspire", "payload": "attached", "crop_x0": 0, "crop_y0": 0},
                {"model": "future_drone", "payload": "none", "crop_x0": 0, "crop_y0": 0}]
        images = [np.zeros((40, 40, 3), np.uint8)] * 2

        def box_in_crop(self, i):
            return (10.0, 10.0, 30.0, 30.0)

    b = PayloadTask(Rows(), _cfg(type_weight=1.0)).batch(np.arange(2), None, None)  # type: ignore[arg-type]
    assert b["type"].tolist() == [DRONE_TYPES.index("inspire"), -100] and b["y"].tolist() == [1, 0]
    assert "type" not in PayloadTask(Rows(), _cfg()).batch(np.arange(2), None, None)  # type: ignore[arg-type]


def test_a_classifier_without_the_head_gains_it_with_its_payload_outputs_unchanged():
    torch.manual_seed(3)
    plain = PayloadNet(_cfg()).eval()
    headed = PayloadNet(_cfg(type_weight=0.5))
    headed.load_state_dict(add_type_outputs(plain.state_dict(), headed))
    x = torch.rand(3, 3, 32, 32)
    torch.testing.assert_close(headed.eval()(x), plain(x))
    resnet = PayloadNet(ClassifierConfig(backbone="resnet18", num_classes=3, input_size=32))
    with pytest.raises(ValueError, match="init: the state's"):
        add_type_outputs(resnet.state_dict(), headed)


def test_checkpoints_round_trip_and_name_a_missing_or_extra_type_head(tmp_path):
    cfg = _cfg(type_weight=0.5)
    net = PayloadNet(cfg).eval()
    path = tmp_path / "typed.pt"
    save_checkpoint(path, "payload", net, cfg.to_dict(), {})
    back = load_payload(path, expect=_cfg(type_weight=2.0))  # the loss weight is not the architecture
    assert back.cfg.n_types == len(DRONE_TYPES)
    x = torch.rand(2, 3, 32, 32)
    torch.testing.assert_close(back(x), net(x))
    with pytest.raises(ValueError, match="with 3 classes and a drone-type head; the requested architecture is "
                                         "mobilenet_v3_small at 32 px with 3 classes$"):
        load_payload(path, expect=_cfg())


@pytest.mark.skipif(not engine_available("x86"), reason="this torch build has no x86 quantized engine")
def test_an_int8_classifier_keeps_its_type_head_through_quantization_aware_training():
    torch.manual_seed(4)
    cfg = ClassifierConfig(backbone="mobilenet_v3_large", num_classes=3, input_size=32, quantize="x86",
                           type_weight=0.5)
    net = PayloadNet(cfg).prepare_qat()
    x = torch.rand(2, 3, 32, 32)
    logits, types = net.forward_all(x)
    assert logits.shape == (2, 3) and types is not None and types.shape == (2, len(DRONE_TYPES))
    net.eval().convert_int8()
    assert net(x).shape == (2, 3) and net.forward_all(x)[1].shape == (2, len(DRONE_TYPES))
