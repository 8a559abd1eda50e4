"""Training of the payload classifier and the distance regressors (``cuav train ...``).

Deterministic given the seed (single process, deterministic kernels, all draws from seeded
generators); the split is by sequence; progress with tqdm; one CSV row per epoch; early
stopping on the validation loss keeps the best epoch; checkpoints load with
``weights_only=True``.
"""

from __future__ import annotations

import csv
import math
import time
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn
from tqdm import tqdm

from perception.checkpoints import save_checkpoint
from perception.data import Augment, CropSet, aim_pixels, resampled_fx, split_by_sequence
from perception.distance.models import DRONE_TYPES, DistanceConfig, DistanceNet, PublishedDistanceCNN
from perception.inputs import distance_patch, geometry_tensor, images_to_tensor, payload_patch, published_patch
from perception.payload.models import ClassifierConfig, PayloadNet
from perception.validation import Config, option

Batch = dict[str, torch.Tensor]


@dataclass(frozen=True)
class TrainConfig(Config):
    """Optimisation settings (the architecture has its own config)."""

    epochs: int = option(20, ge=1, le=1000)
    batch_size: int = option(128, ge=1, le=4096)
    lr: float = option(2e-3, gt=0.0, le=1.0)
    weight_decay: float = option(1e-4, ge=0.0, le=1.0)
    optimizer: str = option("adamw", choices=("adamw", "sgd"), doc="published: SGD lr 0.03 (payload)")
    patience: int = option(5, ge=1, le=1000, doc="epochs without validation improvement before stopping")
    seed: int = option(0, ge=0)
    split: tuple[float, float, float] = option((0.7, 0.15, 0.15), ge=0.0, le=1.0, doc="train/val/test by sequence")
    augment: bool = option(True)
    box_shift: float = option(Augment.box_shift, ge=0.0, le=0.5, doc="training box-centre jitter (std, in box "
                              "sizes); the default matches the env's detector model")
    box_scale: float = option(Augment.box_scale, ge=0.0, le=0.5, doc="training box-size jitter (std of the log size)")
    hue_p: float = option(0.0, ge=0.0, le=1.0, doc="chance of a random hue rotation of a training crop "
                          "(colour invariance: payload colours never rendered)")
    rescale_p: float = option(0.0, ge=0.0, le=1.0, doc="chance of downsampling a training crop as a camera with "
                              "fewer pixels per radian would see it (the geometry is kept: resolution invariance)")
    rescale_min: float = option(Augment.rescale_min, gt=0.0, le=1.0, doc="smallest downsampling scale of rescale_p")
    mirror_p: float = option(0.0, ge=0.0, le=1.0, doc="distance only: chance of mirroring a training crop "
                             "left-right, its full-frame box and aim point mirrored about the image centre (a "
                             "mirrored scene is another plausible one; the payload classifier always flips)")
    mixup: float = option(0.0, ge=0.0, le=10.0, doc="payload only: mixup's Beta(a, a) parameter a (0: off); "
                          "each training batch is blended with a shuffled copy of itself, labels likewise")
    threads: int = option(2, ge=1, le=64, doc="torch CPU threads")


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
                if augment.flip and self.kind == "payload" and rng.random() < 0.5:
                    img, box = _mirror(img, box)
                elif self.kind != "payload" and augment.mirror_p > 0 and rng.random() < augment.mirror_p:
                    img, box = _mirror(img, box)  # no draw when off: older recipes replay exactly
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

    def label(self, r: dict[str, Any]) -> int:
        if self.cfg.num_classes == 2:
            return int(r["loaded"])
        return ("none", "attached", "hanging").index(r["payload"])

    def batch(self, idx, rng, augment):
        images, boxes, _, _ = self._boxes(idx, rng, augment)
        x = images_to_tensor([payload_patch(im, b, self.cfg) for im, b in zip(images, boxes, strict=True)])
        y = torch.tensor([self.label(self.data.rows[i]) for i in idx])
        return {"x": x, "y": y}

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
        return {"x": lam * b["x"] + (1.0 - lam) * b["x"][perm], "y": lam * onehot + (1.0 - lam) * onehot[perm]}

    def loss(self, model, b):
        return nn.functional.cross_entropy(model(b["x"]), b["y"])  # y: class indices, or soft targets (mixup)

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
        kind = torch.tensor([DRONE_TYPES.index(r["model"]) if r["model"] in DRONE_TYPES else -100 for r in rows])
        out = {"x": x, "g": g, "d": d, "type": kind}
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


def evaluate_loss(task: Task, model: nn.Module, idx: np.ndarray, batch_size: int) -> float:
    model.eval()
    total, n = 0.0, 0
    with torch.no_grad():
        for k in range(0, len(idx), batch_size):
            b = task.batch(idx[k:k + batch_size], None, None)
            total += float(task.loss(model, b)) * len(idx[k:k + batch_size])
            n += len(idx[k:k + batch_size])
    return total / max(n, 1)


def fit_temperature(task: PayloadTask, model: PayloadNet, idx: np.ndarray, batch_size: int) -> float:
    """Temperature minimising the validation NLL (calibration); stored in the model."""
    logits, labels = [], []
    model.eval()
    with torch.no_grad():
        for k in range(0, len(idx), batch_size):
            out = task.predict(model, task.batch(idx[k:k + batch_size], None, None))
            logits.append(out["logits"])
            labels.append(out["y"])
    z, y = torch.cat(logits), torch.cat(labels)
    log_t = torch.zeros((), requires_grad=True)
    opt = torch.optim.LBFGS([log_t], lr=0.1, max_iter=100)

    def closure() -> torch.Tensor:
        opt.zero_grad()
        loss = nn.functional.cross_entropy(z / log_t.exp(), y)
        loss.backward()
        return loss

    opt.step(closure)
    t = float(log_t.detach().exp().clamp(0.05, 20.0))
    model.temperature.fill_(t)
    return t


def train(task: Task, cfg: TrainConfig, out: Path, meta: dict[str, Any], log_csv: Path | None = None,
          arch_config: dict[str, Any] | None = None, progress: bool = True,
          on_epoch: Callable[[dict[str, Any]], None] | None = None,
          init_state: dict[str, torch.Tensor] | None = None) -> tuple[nn.Module, dict[str, Any]]:
    """Train ``task`` and write the best checkpoint to ``out``; returns (model, summary).

    ``init_state``: start from these weights (fine-tuning) instead of a fresh initialisation.
    Deterministic kernels are switched on for the run and back to the caller's setting after it
    (int8 inference has no deterministic implementation of some of its ops)."""
    if cfg.mixup > 0 and not task.mixable:
        raise task.mixup_refused(cfg.mixup)
    before = torch.are_deterministic_algorithms_enabled()
    torch.use_deterministic_algorithms(True)
    try:
        return _train(task, cfg, out, meta, log_csv, arch_config, progress, on_epoch, init_state)
    finally:
        torch.use_deterministic_algorithms(before)


def _train(task: Task, cfg: TrainConfig, out: Path, meta: dict[str, Any], log_csv: Path | None,
           arch_config: dict[str, Any] | None, progress: bool, on_epoch: Callable[[dict[str, Any]], None] | None,
           init_state: dict[str, torch.Tensor] | None) -> tuple[nn.Module, dict[str, Any]]:
    torch.manual_seed(cfg.seed)
    torch.set_num_threads(cfg.threads)
    rng = np.random.default_rng(cfg.seed)
    tr, va, te = (np.asarray(s) for s in split_by_sequence(task.data.rows, cfg.split, cfg.seed))
    if len(tr) == 0 or len(va) == 0:
        raise ValueError(f"data: {len(task.data)} samples in {len({r['sequence'] for r in task.data.rows})} "
                         "sequences are too few for a train/val split; generate more")
    model = task.model()
    if init_state is not None:
        model.load_state_dict(init_state)
    model = task.prepare(model)
    params = [p for p in model.parameters() if p.requires_grad]
    if cfg.optimizer == "adamw":
        opt: torch.optim.Optimizer = torch.optim.AdamW(params, lr=cfg.lr, weight_decay=cfg.weight_decay)
    else:
        opt = torch.optim.SGD(params, lr=cfg.lr, momentum=0.9, weight_decay=cfg.weight_decay)
    steps = cfg.epochs * math.ceil(len(tr) / cfg.batch_size)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=cfg.lr, total_steps=steps, pct_start=0.15)
    augment = Augment(box_shift=cfg.box_shift, box_scale=cfg.box_scale, hue_p=cfg.hue_p, rescale_p=cfg.rescale_p,
                      rescale_min=cfg.rescale_min, mirror_p=cfg.mirror_p) if cfg.augment else None
    best, best_state, stale, history = math.inf, None, 0, []
    t0 = time.perf_counter()
    if log_csv:  # like the checkpoint, the log may go to a folder that does not exist yet
        Path(log_csv).parent.mkdir(parents=True, exist_ok=True)
    log = open(log_csv, "w", newline="") if log_csv else None
    writer = csv.DictWriter(log, fieldnames=["epoch", "train_loss", "val_loss", "lr", "seconds"]) if log else None
    if writer:
        writer.writeheader()
    bar = tqdm(range(cfg.epochs), desc=f"train {task.kind}", unit="epoch", disable=not progress)
    for epoch in bar:
        model.train()
        order = rng.permutation(tr)
        total = 0.0
        for k in range(0, len(order), cfg.batch_size):
            b = task.batch(order[k:k + cfg.batch_size], rng, augment)
            if cfg.mixup > 0:  # no draw when off: older recipes replay exactly
                b = task.mix(b, rng, cfg.mixup)
            opt.zero_grad()
            loss = task.loss(model, b)
            loss.backward()
            opt.step()
            sched.step()
            total += loss.item() * len(order[k:k + cfg.batch_size])
        val = evaluate_loss(task, model, va, cfg.batch_size)
        row = {"epoch": epoch + 1, "train_loss": total / len(tr), "val_loss": val, "lr": sched.get_last_lr()[0],
               "seconds": time.perf_counter() - t0}
        history.append(row)
        if writer:
            writer.writerow(row)
            log.flush()  # type: ignore[union-attr]
        if on_epoch:
            on_epoch(row)
        bar.set_postfix(train=f"{row['train_loss']:.4f}", val=f"{val:.4f}")
        if val < best - 1e-6:
            best, stale = val, 0
            best_state = {k: v.detach().clone() for k, v in model.state_dict().items()}
        else:
            stale += 1
            if stale >= cfg.patience:
                break
    if log:
        log.close()
    assert best_state is not None
    model.load_state_dict(best_state)
    extra: dict[str, Any] = {}
    if isinstance(task, PayloadTask):
        extra["temperature"] = fit_temperature(task, model, va, cfg.batch_size)  # type: ignore[arg-type]
    model = task.finish(model.eval())
    summary = {"epochs_run": len(history), "best_val_loss": best, "train_seconds": time.perf_counter() - t0,
               "samples": {"train": len(tr), "val": len(va), "test": len(te)}, "history": history, **extra}
    save_checkpoint(out, task.kind, model, arch_config or {}, {**meta, "train_config": cfg.to_dict(),
                                                               **{k: v for k, v in summary.items() if k != "history"}})
    return model.eval(), summary
