"""What differs between the three trained models (``cuav train``): each task's inputs, augmented
batches, model, loss and predictions. The loop that trains any of them is :mod:`perception.train`."""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import numpy as np
import torch
from torch import nn

from perception.data import Augment, CropSet, aim_pixels, resampled_fx
from perception.distance.models import DistanceConfig, DistanceNet, PublishedDistanceCNN
from perception.inputs import distance_patch, geometry_tensor, images_to_tensor, payload_patch, published_patch
from perception.payload.models import ClassifierConfig, PayloadNet
from perception.types import DRONE_TYPES

Batch = dict[str, torch.Tensor]


class Task(ABC):
    """What differs between the three models: inputs, forward, loss, predictions."""

    kind = ""
    mixable = False  # whether :meth:`mix` (``TrainConfig.mixup``) applies to this task's labels

    def __init__(self, data: CropSet):
        self.data = data

    @abstractmethod
    def batch(self, idx: np.ndarray, rng: np.random.Generator | None, augment: Augment | None) -> Batch:
        """Tensors for samples ``idx`` (augmented when ``augment`` and ``rng`` are given)."""

    @abstractmethod
    def model(self) -> nn.Module:
        """A fresh, untrained model."""

    def prepare(self, model: nn.Module) -> nn.Module:
        """The model as trained, after any initial weights are loaded (quantization-aware training
        fuses and fake-quantizes here); the model itself by default."""
        return model

    def finish(self, model: nn.Module) -> nn.Module:
        """The trained model as saved (quantization-aware training converts to int8 here)."""
        return model

    @abstractmethod
    def loss(self, model: nn.Module, b: Batch) -> torch.Tensor:
        """Mean training loss of a batch."""

    @abstractmethod
    def predict(self, model: nn.Module, b: Batch) -> dict[str, torch.Tensor]:
        """Predictions and targets of a batch."""

    def mix(self, b: Batch, rng: np.random.Generator, alpha: float) -> Batch:
        """Mixup of a training batch; only tasks with ``mixable`` have one (the others refuse it)."""
        raise self.mixup_refused(alpha)

    def mixup_refused(self, alpha: float) -> ValueError:
        """The error for mixup asked of a task without it (raised by :func:`train` before it starts)."""
        return ValueError(f"mixup: {alpha} given for the {self.kind} task; mixup applies to the payload "
                          "classifier only (0 turns it off)")

    def mirror_chance(self, augment: Augment) -> float:
        """Chance of mirroring a training scene left-right (``Augment.mirror_p`` for the range tasks)."""
        return augment.mirror_p

    def _boxes(self, idx: np.ndarray, rng: np.random.Generator | None, augment: Augment | None
               ) -> tuple[list[np.ndarray], list[tuple[float, ...]], list[tuple[float, ...]], np.ndarray]:
        """Images (augmented), the (jittered) box in crop and in full-frame pixels, and which
        samples were mirrored with their full-frame geometry (``Augment.mirror_p``, range tasks)."""
        images, crop_boxes, full_boxes = [], [], []
        mirrored = np.zeros(len(idx), dtype=bool)
        for i in idx:
            r = self.data.rows[i]
            box = self.data.box_in_crop(i)
            img = self.data.images[i]
            if augment is not None and rng is not None:
                box = augment.jitter_box(box, rng)
            # the full-frame box gives the geometry: kept as jittered, whatever the crop's resolution
            full = (box[0] + r["crop_x0"], box[1] + r["crop_y0"], box[2] + r["crop_x0"], box[3] + r["crop_y0"])
            if augment is not None and rng is not None:
                if augment.rescale_p > 0 and rng.random() < augment.rescale_p:  # no draw when off
                    img, box = augment.rescale(img, box, rng)
                img = augment.image(img, rng)
                chance = self.mirror_chance(augment)
                if chance > 0 and rng.random() < chance:  # no draw when off: older recipes replay exactly
                    img, box = _mirror(img, box)
                    frame_w = r["image_width"]  # the principal point is the image centre (geometry_tensor)
                    full = (frame_w - full[2], full[1], frame_w - full[0], full[3])
                    mirrored[len(images)] = True
            images.append(img)
            crop_boxes.append(box)
            full_boxes.append(full)
        return images, crop_boxes, full_boxes, mirrored


def _mirror(img: np.ndarray, box: tuple[float, ...]) -> tuple[np.ndarray, tuple[float, ...]]:
    """``img`` mirrored left-right and ``box`` (in its pixels) with it."""
    w = img.shape[1]
    return np.ascontiguousarray(img[:, ::-1]), (w - box[2], box[1], w - box[0], box[3])


class PayloadTask(Task):
    kind = "payload"
    mixable = True

    def __init__(self, data: CropSet, cfg: ClassifierConfig):
        super().__init__(data)
        self.cfg = cfg

    def mirror_chance(self, augment: Augment) -> float:
        return 0.5 if augment.flip else 0.0  # a payload reads the same mirrored; its geometry is not used

    def label(self, r: dict[str, Any]) -> int:
        if self.cfg.num_classes == 2:
            return int(r["loaded"])
        return ("none", "attached", "hanging").index(r["payload"])

    def batch(self, idx, rng, augment):
        images, boxes, _, _ = self._boxes(idx, rng, augment)
        x = images_to_tensor([payload_patch(im, b, self.cfg) for im, b in zip(images, boxes, strict=True)])
        y = torch.tensor([self.label(self.data.rows[i]) for i in idx])
        out = {"x": x, "y": y}
        if self.cfg.n_types:
            out["type"] = type_labels([self.data.rows[i] for i in idx])
        return out

    def model(self):
        return PayloadNet(self.cfg)

    def prepare(self, model):
        return model.prepare_qat() if self.cfg.quantize != "none" else model

    def finish(self, model):
        return model.convert_int8() if self.cfg.quantize != "none" else model

    def mix(self, b: Batch, rng: np.random.Generator, alpha: float) -> Batch:
        """Mixup (Zhang et al., ICLR 2018): the batch blended with a shuffled copy of itself by
        one lambda ~ Beta(alpha, alpha), the one-hot labels likewise (soft targets)."""
        lam = float(rng.beta(alpha, alpha))
        perm = torch.from_numpy(rng.permutation(len(b["y"])))
        onehot = nn.functional.one_hot(b["y"], self.cfg.num_classes).float()
        out = {"x": lam * b["x"] + (1.0 - lam) * b["x"][perm], "y": lam * onehot + (1.0 - lam) * onehot[perm]}
        if "type" in b:
            t = soft_types(b["type"], self.cfg.n_types)
            out["type"] = lam * t + (1.0 - lam) * t[perm]
        return out

    def loss(self, model, b):
        logits, types = model.forward_all(b["x"])
        loss = nn.functional.cross_entropy(logits, b["y"])  # y: class indices, or soft targets (mixup)
        if types is None or "type" not in b:
            return loss
        t = b["type"] if b["type"].dtype.is_floating_point else soft_types(b["type"], self.cfg.n_types)
        known = t.sum(dim=1) > 0  # a sample of unknown type (both, after mixup) is left out of the type loss
        if bool(known.any()):
            loss = loss + self.cfg.type_weight * -(t[known] * torch.log_softmax(types[known], dim=1)).sum(dim=1).mean()
        return loss

    def predict(self, model, b):
        logits = model(b["x"])
        return {"logits": logits, "y": b["y"]}


class DistanceTask(Task):
    kind = "distance"

    def __init__(self, data: CropSet, cfg: DistanceConfig):
        super().__init__(data)
        self.cfg = cfg
        self.aim_px = aim_pixels(data.rows) if cfg.aim_weight > 0 else None  # fixed per sample: once

    def batch(self, idx, rng, augment):
        images, boxes, full, mirrored = self._boxes(idx, rng, augment)
        rows = [self.data.rows[i] for i in idx]
        x = images_to_tensor([distance_patch(im, b, self.cfg) for im, b in zip(images, boxes, strict=True)])
        # a rescaled crop (rescale_p) has fewer pixels per radian than its camera: pixel_scale's input
        crop_fx = [resampled_fx(r["fx"], self.data.images[i], im) for r, im, i in zip(rows, images, idx, strict=True)]
        g = geometry_tensor(full, [r["fx"] for r in rows], [r["image_width"] for r in rows],
                            [r["image_height"] for r in rows], crop_fx)
        d = torch.tensor([r["distance_m"] for r in rows], dtype=torch.float32)
        out = {"x": x, "g": g, "d": d, "type": type_labels(rows)}
        if self.aim_px is not None:
            aim_px = self.aim_px[idx].copy()
            widths = np.array([r["image_width"] for r in rows], dtype=float)
            aim_px[mirrored, 0] = widths[mirrored] - aim_px[mirrored, 0]  # mirrored with its scene
            out["aim"] = aim_offsets(aim_px, full)
        return out

    def model(self):
        return DistanceNet(self.cfg)

    def loss(self, model, b):
        mu, log_var, types, aim = model.forward_all(b["x"], b["g"])
        err = mu - torch.log(b["d"])
        loss = log_distance_loss(err, log_var, self.cfg.loss, self.cfg.beta)
        if types is not None and bool((b["type"] >= 0).any()):
            loss = loss + self.cfg.type_weight * nn.functional.cross_entropy(types, b["type"], ignore_index=-100)
        if aim is not None:
            loss = loss + self.cfg.aim_weight * nn.functional.huber_loss(aim, b["aim"], delta=0.1)
        return loss

    def predict(self, model, b):
        out = model.forward_all(b["x"], b["g"])
        d, sigma = DistanceNet.to_metres(out.mu, out.log_var)
        pred = {"distance": d, "sigma": sigma, "true": b["d"]}
        if out.aim is not None:
            pred["aim"], pred["aim_true"] = out.aim, b["aim"]
        return pred


def type_labels(rows: list[dict[str, Any]]) -> torch.Tensor:
    """Each row's index in :data:`DRONE_TYPES`, or -100 (left out of a type loss) for a type outside it."""
    return torch.tensor([DRONE_TYPES.index(r["model"]) if r["model"] in DRONE_TYPES else -100 for r in rows])


def soft_types(labels: torch.Tensor, n_types: int) -> torch.Tensor:
    """One-hot rows of :func:`type_labels`; a row of unknown type (-100) is all zero."""
    return nn.functional.one_hot(labels.clamp(min=0), n_types).float() * (labels >= 0).float()[:, None]


def log_distance_loss(err: torch.Tensor, log_var: torch.Tensor, kind: str, beta: float = 0.5) -> torch.Tensor:
    """Batch loss of log-distance errors ``err`` (N,) with predicted log-variances (N,).

    ``beta_nll``: each sample's NLL times its detached variance**beta, the weights normalised to
    mean 1 over the batch (so the range keeps its weight beside the aim loss); beta = 1 fits the
    mean as a squared error would, whatever variance is predicted."""
    if kind in ("nll", "beta_nll"):
        nll = 0.5 * (err * err * torch.exp(-log_var) + log_var)
        if kind == "beta_nll":
            weight = torch.exp(beta * log_var).detach()
            nll = nll * weight / weight.mean()
        return nll.mean()
    if kind == "huber":
        return nn.functional.huber_loss(err, torch.zeros_like(err), delta=0.1) + 0.01 * log_var.pow(2).mean()
    return (err * err).mean() + 0.01 * log_var.pow(2).mean()


def aim_offsets(pixels: np.ndarray, boxes: list[tuple[float, ...]]) -> torch.Tensor:
    """(N, 2) offsets ((u - box centre) / w, (v - box centre) / h) of aim pixels from (jittered) boxes."""
    b = np.asarray(boxes, dtype=np.float64)
    w, h = np.maximum(b[:, 2] - b[:, 0], 0.5), np.maximum(b[:, 3] - b[:, 1], 0.5)
    du = (pixels[:, 0] - 0.5 * (b[:, 0] + b[:, 2])) / w
    dv = (pixels[:, 1] - 0.5 * (b[:, 1] + b[:, 3])) / h
    return torch.tensor(np.stack([du, dv], axis=1), dtype=torch.float32)


class PublishedDistanceTask(Task):
    kind = "published_distance"

    def __init__(self, data: CropSet, with_box_size: bool = True):
        super().__init__(data)
        self.with_box_size = with_box_size

    def batch(self, idx, rng, augment):
        images, boxes, _, _ = self._boxes(idx, rng, augment)
        x = images_to_tensor([published_patch(im, b) for im, b in zip(images, boxes, strict=True)])
        wh = torch.tensor([[b[2] - b[0], b[3] - b[1]] for b in boxes], dtype=torch.float32)
        d = torch.tensor([self.data.rows[i]["distance_m"] for i in idx], dtype=torch.float32)
        return {"x": x, "wh": wh, "d": d}

    def model(self):
        return PublishedDistanceCNN(self.with_box_size)

    def loss(self, model, b):
        return nn.functional.mse_loss(model(b["x"], b["wh"]) / 100.0, b["d"] / 100.0)

    def predict(self, model, b):
        return {"distance": model(b["x"], b["wh"]), "true": b["d"]}
