"""Payload classifier: a factory over torchvision backbones, trained from scratch by us.

Nothing is downloaded: every backbone is built with ``weights=None``. The head is binary
(loaded / unloaded) or three-way (none / attached / hanging); probabilities are calibrated
by a temperature fitted on the validation split (stored in the checkpoint).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch
from torch import nn
from torchvision import models

from perception.payload.quantized import (
    ENGINES,
    QUANTIZABLE,
    convert_int8,
    int8_skeleton,
    prepare_qat,
    quantizable_backbone,
)
from perception.types import DRONE_TYPES
from perception.validation import Config, ConfigError, option

BACKBONES = ("resnet18", "resnet34", "resnet50", "resnet101", "efficientnet_b0", "efficientnet_b2",
             "mobilenet_v3_small", "mobilenet_v3_large")
CLASS_NAMES = {2: ("unloaded", "loaded"), 3: ("none", "attached", "hanging")}


@dataclass(frozen=True)
class ClassifierConfig(Config):
    """Architecture of a payload classifier (stored in its checkpoint)."""

    backbone: str = option("mobilenet_v3_small", choices=BACKBONES)
    input_size: int = option(64, ge=32, le=512, doc="square input side (px); published: 255")
    num_classes: int = option(2, choices=(2, 3), doc="2: unloaded/loaded; 3: none/attached/hanging")
    width_mult: float = option(1.0, gt=0.1, le=2.0, doc="channel multiplier (MobileNetV3 only)")
    context: float = option(1.6, ge=1.0, le=4.0, doc="crop side = context x the box's longer side")
    quantize: str = option("none", choices=("none", *ENGINES), doc="int8 kernels for this engine "
                           "(perception/payload/quantized.py); none: float32")
    flip_average: bool = option(False, doc="at inference, the mean of the class probabilities of the crop and "
                                "of its mirror image (training already flips crops; the weights are unchanged)")
    type_weight: float = option(0.0, ge=0.0, le=10.0, doc="weight of an auxiliary drone-type loss (0: no type "
                                "head): the last layer also scores the five types, so the features must tell an "
                                "Inspire's own pod from an attached box; inference reads only the payload classes")

    @property
    def n_types(self) -> int:
        """Outputs of the auxiliary type head (0 without one)."""
        return len(DRONE_TYPES) if self.type_weight > 0 else 0

    def validate(self) -> None:
        if self.width_mult != 1.0 and not self.backbone.startswith("mobilenet"):
            raise ConfigError("width_mult", f"{self.width_mult!r} is only allowed for mobilenet backbones")
        if self.quantize != "none" and (self.backbone not in QUANTIZABLE or self.width_mult != 1.0):
            raise ConfigError("quantize", f"{self.quantize!r} needs a backbone torchvision can quantize "
                              f"({sorted(QUANTIZABLE)}, width_mult 1); got {self.backbone} x {self.width_mult}")


def build_classifier(cfg: ClassifierConfig) -> nn.Module:
    """An untrained float network of ``cfg``'s architecture (N, 3, S, S) -> (N, num_classes + n_types)
    logits (the payload classes first); with ``cfg.quantize``, torchvision's quantizable version (the
    same state-dict names), not yet fused or converted (:mod:`perception.payload.quantized`)."""
    outputs = cfg.num_classes + cfg.n_types
    if cfg.quantize != "none":
        net = quantizable_backbone(cfg.backbone, outputs)
    else:
        ctor = getattr(models, cfg.backbone)
        kwargs: dict[str, Any] = {"weights": None, "num_classes": outputs}
        if cfg.backbone.startswith("mobilenet"):
            kwargs["width_mult"] = cfg.width_mult
        net = ctor(**kwargs)
    for m in net.modules():  # torchvision's MobileNet/EfficientNet use momentum 0.01, tuned for ImageNet-length
        if isinstance(m, nn.BatchNorm2d):  # runs; with a few thousand steps the running stats would lag
            m.momentum = 0.1
    return net


class PayloadNet(nn.Module):
    """Backbone plus the input normalisation and the calibration temperature."""

    MEAN = (0.5, 0.5, 0.5)
    STD = (0.25, 0.25, 0.25)

    def __init__(self, cfg: ClassifierConfig):
        super().__init__()
        self.cfg = cfg
        self.backbone = build_classifier(cfg)
        self.register_buffer("mean", torch.tensor(self.MEAN).view(1, 3, 1, 1))
        self.register_buffer("std", torch.tensor(self.STD).view(1, 3, 1, 1))
        self.register_buffer("temperature", torch.ones(()))

    @classmethod
    def int8(cls, cfg: ClassifierConfig) -> PayloadNet:
        """The converted int8 network of a ``cfg`` with ``quantize`` set, to load a checkpoint into."""
        net = cls(cfg)
        net.backbone = int8_skeleton(net.backbone, cfg.quantize)
        return net

    def prepare_qat(self) -> PayloadNet:
        """Fuse and fake-quantize the backbone in place (quantization-aware fine-tuning, ``cfg.quantize``)."""
        self.backbone = prepare_qat(self.backbone, self.cfg.quantize)
        return self

    def convert_int8(self) -> PayloadNet:
        """A :meth:`prepare_qat` network converted in place to int8 kernels."""
        self.backbone = convert_int8(self.backbone, self.cfg.quantize)
        return self

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Raw payload logits for images in [0, 1], shape (N, 3, S, S)."""
        return self.forward_all(x)[0]

    def forward_all(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor | None]:
        """Raw payload logits and, with a type head (``cfg.type_weight``), the drone-type logits
        (classes :data:`~perception.types.DRONE_TYPES`), else None."""
        out = self.backbone((x - self.mean) / self.std)
        k = self.cfg.num_classes
        return (out[:, :k], out[:, k:]) if self.cfg.n_types else (out, None)

    def probabilities(self, x: torch.Tensor) -> torch.Tensor:
        """Calibrated class probabilities (softmax of logits / temperature); with
        ``cfg.flip_average``, their mean over the image and its left-right mirror (one batch)."""
        if not self.cfg.flip_average:
            return torch.softmax(self.forward(x) / self.temperature, dim=1)
        both = torch.softmax(self.forward(torch.cat([x, torch.flip(x, dims=[3])])) / self.temperature, dim=1)
        return both.unflatten(0, (2, -1)).mean(dim=0)

    def prob_loaded(self, x: torch.Tensor) -> torch.Tensor:
        """P(loaded) per image: the loaded class, or attached + hanging for three classes."""
        probs = self.probabilities(x)
        return probs[:, 1] if self.cfg.num_classes == 2 else probs[:, 1:].sum(dim=1)


def add_type_outputs(state: dict[str, torch.Tensor], net: PayloadNet) -> dict[str, torch.Tensor]:
    """A state dict of a classifier without a type head, fitted to ``net`` (one with it): every
    tensor as it was, and the last layer's rows for the type outputs taken from ``net``'s fresh
    initialisation, so that fine-tuning starts from the trained payload classes."""
    fresh = net.state_dict()
    out = {}
    for key, value in fresh.items():
        old = state.get(key)
        if old is not None and old.shape == value.shape:
            out[key] = old
        elif old is not None and old.shape[1:] == value.shape[1:] and old.shape[0] == net.cfg.num_classes:
            out[key] = torch.cat([old, value[old.shape[0]:]])
        else:
            raise ValueError(f"init: the state's {key!r} has shape {tuple(old.shape) if old is not None else None}; "
                             f"the classifier with a type head needs {tuple(value.shape)}")
    return out
