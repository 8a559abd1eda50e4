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
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn
from tqdm import tqdm

from perception.checkpoints import save_checkpoint
from perception.data import Augment, split_by_sequence
from perception.payload.models import PayloadNet
from perception.tasks import PayloadTask, Task
from perception.validation import Config, option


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
