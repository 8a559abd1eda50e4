"""An int8 payload classifier: quantization-aware fine-tuning and the converted network.

With one small crop per call the float classifier is most of the perception path's time on a
CPU (SPEC: both shipped models within 5 ms per crop on one core). int8 convolutions cost about
half as much. The backbones come from ``torchvision.models.quantization``, whose float modules
have the state-dict names of the plain torchvision backbones, so a float checkpoint of ours
loads into them unchanged. The steps are torch's own (``torch.ao.quantization``):

1. :func:`prepare_qat` fuses conv + batch norm (+ activation) and inserts fake quantization,
   so fine-tuning (``cuav train payload --quantize ENGINE --init FLOAT.pt``) learns weights
   that survive rounding to int8.
2. :func:`convert_int8` replaces the modules by int8 kernels for the engine (``x86``: fbgemm /
   oneDNN on Intel and AMD CPUs; ``qnnpack``: ARM).
3. :func:`int8_skeleton` turns a float backbone into the converted architecture, for loading a checkpoint.

Only the backbones torchvision has quantizable versions of are allowed (:data:`QUANTIZABLE`).
Selecting an engine sets torch's process-wide ``torch.backends.quantized.engine``.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import torch
import torch.ao.quantization as tq
from torch import nn
from torchvision.models import quantization as qmodels

QUANTIZABLE: dict[str, Callable[..., nn.Module]] = {
    "mobilenet_v3_large": qmodels.mobilenet_v3_large,
    "resnet18": qmodels.resnet18,
    "resnet50": qmodels.resnet50,
}
ENGINES = ("x86", "qnnpack")


def quantizable_backbone(backbone: str, num_classes: int) -> nn.Module:
    """A float ``backbone`` with quant/dequant stubs and fusable blocks, untrained; its
    state-dict names are those of the plain torchvision network."""
    return QUANTIZABLE[backbone](weights=None, quantize=False, num_classes=num_classes)


def engine_available(engine: str) -> bool:
    """Whether this torch build runs int8 kernels of ``engine``."""
    return engine in ENGINES and engine in torch.backends.quantized.supported_engines


def use_engine(engine: str) -> None:
    """Make ``engine`` torch's quantized engine; ValueError naming it when this build lacks it."""
    if not engine_available(engine):
        supported = [e for e in ENGINES if engine_available(e)]
        raise ValueError(f"quantize: {engine!r} is not available in this torch build; available here: {supported} "
                         "(use the float classifier where none is)")
    torch.backends.quantized.engine = engine


@contextmanager
def _quiet() -> Iterator[None]:
    # torch.ao.quantization's eager mode is marked for migration to torchao; it works in the pinned torch
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", category=DeprecationWarning)
        warnings.filterwarnings("ignore", category=UserWarning, module=r"torch\.ao")
        yield


def prepare_qat(backbone: nn.Module, engine: str) -> nn.Module:
    """``backbone`` (float, trained or not) fused and fake-quantized in place for training."""
    use_engine(engine)
    with _quiet():
        backbone.train()
        backbone.fuse_model(is_qat=True)  # type: ignore[operator]
        backbone.qconfig = tq.get_default_qat_qconfig(engine)
        tq.prepare_qat(backbone, inplace=True)
    return backbone


def convert_int8(backbone: nn.Module, engine: str) -> nn.Module:
    """A fake-quantized ``backbone`` (:func:`prepare_qat`) converted in place to int8 kernels."""
    use_engine(engine)
    with _quiet():
        tq.convert(backbone.eval(), inplace=True)
    return backbone


def int8_skeleton(backbone: nn.Module, engine: str) -> nn.Module:
    """A float quantizable ``backbone`` (:func:`quantizable_backbone`) turned in place into the
    converted int8 architecture with placeholder weights, to load a state into."""
    use_engine(engine)
    with _quiet():
        backbone.eval().fuse_model(is_qat=False)  # type: ignore[operator]
        backbone.qconfig = tq.get_default_qconfig(engine)
        tq.prepare(backbone, inplace=True)
        backbone(torch.zeros(1, 3, 32, 32))  # observers need one pass before convert; the values are replaced on load
        tq.convert(backbone, inplace=True)
    return backbone
