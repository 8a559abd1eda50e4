"""``cuav train payload|distance`` (``cuav evaluate perception`` is :mod:`cuav_cli.perception_eval_cmd`)."""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from perception.validation import check_output


def command_line(args: argparse.Namespace) -> str:
    """The command line of this run (``main(argv)`` called from Python records ``argv``, not the caller's)."""
    return "cuav " + shlex.join(getattr(args, "argv", sys.argv[1:]))


def dataset_info(data: Path) -> dict[str, Any]:
    """The generator config a dataset folder records in its dataset.json (empty for data made elsewhere)."""
    info = Path(data) / "dataset.json"
    if info.is_file():
        return json.loads(info.read_text()).get("config", {})
    return {}


def train_model(task: str, data: Path | Sequence[Path], out: Path, *, backbone: str = "mobilenet_v3_small",
                input_size: int | None = None, classes: int = 2, arch: str = "ours", loss: str | None = None,
                aim_weight: float | None = None, width: int | None = None, blocks: int | None = None,
                epochs: int = 20, batch_size: int = 128, lr: float = 2e-3, weight_decay: float | None = None,
                seed: int = 0, log: Path | None = None, progress: bool = True, command: str | None = None,
                init: Path | None = None, hue_p: float = 0.0, mixup: float = 0.0, threads: int = 2,
                rescale_p: float = 0.0, rescale_min: float = 0.5, pixel_scale: bool | None = None,
                quantize: str = "none", mirror_p: float = 0.0, type_weight: float | None = None) -> dict[str, Any]:
    """Train one model on the dataset folder ``data`` (or several, joined with
    :func:`~perception.data.join_crops`); returns the training summary.

    ``init``: a checkpoint of the same architecture to start from (fine-tuning); its own
    training command is kept in the new checkpoint's metadata. A payload checkpoint may have
    another input size than ``input_size``: the run fine-tunes it at the new resolution.
    ``input_size`` (both tasks), ``width`` and ``blocks`` (our distance regressor) default to the configs'
    defaults (:class:`ClassifierConfig`, :class:`DistanceConfig`) when None.
    ``hue_p``: the chance of a random hue rotation of a training crop (``TrainConfig.hue_p``);
    ``mixup``: mixup's Beta parameter, payload only (``TrainConfig.mixup``, 0 = off).
    ``rescale_p`` / ``rescale_min``: the chance and the smallest scale of showing a training crop at a
    lower resolution, its geometry kept (``TrainConfig.rescale_p``); ``pixel_scale``: our regressor also
    reads the crop's pixels per radian (``DistanceConfig.pixel_scale``; an ``init`` without that input
    gains it with zero weights). ``quantize`` (payload): an engine (``x86``, ``qnnpack``) for
    quantization-aware training, saved as an int8 network (``ClassifierConfig.quantize``); ``init``
    is then the float classifier to start from.
    ``mirror_p`` (distance): the chance of mirroring a training scene left-right, its geometry and aim
    point with it (``TrainConfig.mirror_p``; the classifier flips its crops always).
    ``type_weight`` (payload, distance ours): the weight of an auxiliary drone-type loss, which adds a
    type head (``ClassifierConfig.type_weight``, ``DistanceConfig.type_weight``); a payload ``init``
    without one gains it, freshly initialised.
    ``threads``: torch CPU threads (``TrainConfig.threads``); ``weight_decay``: AdamW's decoupled
    weight decay (``TrainConfig.weight_decay`` when None)."""
    from dataclasses import replace

    from perception.checkpoints import checkpoint_meta, load_payload, load_published_distance
    from perception.data import join_crops, load_crops, shared_fx
    from perception.distance.models import DistanceConfig
    from perception.payload.models import ClassifierConfig
    from perception.tasks import DistanceTask, PayloadTask, PublishedDistanceTask
    from perception.train import TrainConfig
    from perception.train import train as run_training

    if mirror_p > 0 and task != "distance":
        raise ValueError(f"mirror_p: {mirror_p} given for the {task} task; it mirrors a range task's scene and "
                         "geometry (cuav train distance); the payload classifier flips its crops always")
    folders = [Path(data)] if isinstance(data, (str, Path)) else [Path(d) for d in data]
    resolved = [d.resolve() for d in folders]
    twice = sorted({str(d) for d, r in zip(folders, resolved, strict=True) if resolved.count(r) > 1})
    if twice:
        raise ValueError(f"data: {', '.join(map(repr, twice))} given more than once; each folder is read once")
    crops = join_crops([load_crops(d) for d in folders])
    published = task == "distance" and arch == "published"
    misplaced = [k for k, v in (("width", width), ("blocks", blocks), ("pixel_scale", pixel_scale),
                                ("input_size", input_size if published else None),
                                ("type_weight", type_weight if task == "distance" else None))
                 if v is not None and not (task == "distance" and arch == "ours")]
    if misplaced:
        raise ValueError(f"{', '.join(misplaced)}: options of our distance regressor (cuav train distance --arch "
                         f"ours), not of {'the published CNN (fixed 80 x 150 input)' if published else task}")
    if quantize != "none" and task != "payload":
        raise ValueError(f"quantize: {quantize!r} is an option of the payload classifier, not of the {task} regressor")
    decay = {} if weight_decay is None else {"weight_decay": weight_decay}
    cfg = TrainConfig(epochs=epochs, batch_size=batch_size, lr=lr, seed=seed, hue_p=hue_p, mixup=mixup, threads=threads,
                      rescale_p=rescale_p, rescale_min=rescale_min, mirror_p=mirror_p, **decay)
    if task == "payload":
        sized = {k: v for k, v in (("input_size", input_size), ("type_weight", type_weight)) if v is not None}
        arch_cfg = ClassifierConfig(backbone=backbone, num_classes=classes, quantize=quantize, **sized)
        job, arch_dict = PayloadTask(crops, arch_cfg), arch_cfg.to_dict()
    elif task == "distance" and arch == "ours":
        options = {k: v for k, v in (("loss", loss), ("aim_weight", aim_weight), ("input_size", input_size),
                                     ("width", width), ("blocks", blocks), ("pixel_scale", pixel_scale),
                                     ("type_weight", type_weight))
                   if v is not None}
        arch_cfg = DistanceConfig.from_dict(options)
        fx = shared_fx(crops.rows)  # the net learns at this camera's pixels per radian (DistanceNet.canonical_fx)
        focal = {} if fx is None else {"canonical_fx": fx}
        job, arch_dict = DistanceTask(crops, arch_cfg), {**arch_cfg.to_dict(), **focal}
    elif task == "distance" and arch == "published":
        job, arch_dict = PublishedDistanceTask(crops, with_box_size=True), {"with_box_size": True}
    else:
        raise ValueError(f"task: {task!r} / arch {arch!r} is not allowed; "
                         "payload, or distance with arch ours|published")
    meta = {"command": command or "train_model() from Python", "data": " ".join(str(d) for d in folders),
            "data_info": dataset_info(folders[0]), "seed": seed}
    if len(folders) > 1:
        meta["data_info_all"] = {str(d): dataset_info(d) for d in folders}
    init_state = None
    if init is not None:  # the loaders name a mismatch between the checkpoint and the requested architecture
        if task == "payload":
            from perception.payload.models import PayloadNet, add_type_outputs
            start = load_payload(Path(init), expect=replace(arch_cfg, quantize="none"), any_input_size=True,
                                 without_type_head=True)
            gains_types = arch_cfg.n_types > 0 and not start.cfg.n_types
            kind = "payload"
        elif arch == "ours":
            start, kind = _load_distance_init(Path(init), arch_cfg), "distance"
        else:
            start, kind = load_published_distance(Path(init)), "published_distance"
        init_state = start.state_dict()
        if task == "payload" and gains_types:
            init_state = add_type_outputs(init_state, PayloadNet(replace(arch_cfg, quantize="none")))
        if kind == "distance" and arch_cfg.pixel_scale and not start.cfg.pixel_scale:
            from perception.distance.models import DistanceNet
            init_state = DistanceNet.add_pixel_scale_input(init_state)
        meta["init"] = {"weights": str(init), **{k: v for k, v in checkpoint_meta(Path(init), kind).items()
                                                 if k in ("command", "data", "seed", "epochs_run")}}
        if task == "payload":  # may differ from the new input size (fine-tuning to a higher resolution)
            meta["init"]["input_size"] = start.cfg.input_size
    _, summary = run_training(job, cfg, out, meta, log_csv=log, arch_config=arch_dict, progress=progress,
                              init_state=init_state)
    return summary


def _load_distance_init(path: Path, arch_cfg: Any) -> Any:
    """The regressor to fine-tune from: the requested architecture, or the same one without the
    pixel_scale input that the run adds (``DistanceNet.add_pixel_scale_input``)."""
    from dataclasses import replace

    from perception.checkpoints import load_distance, read_checkpoint
    widen = arch_cfg.pixel_scale and not read_checkpoint(path, "distance")["config"].get("pixel_scale", False)
    return load_distance(path, expect=replace(arch_cfg, pixel_scale=False) if widen else arch_cfg)


def _cmd_train(args: argparse.Namespace) -> int:
    given = {"--backbone": args.backbone, "--classes": args.classes, "--loss": args.loss,
             "--aim-weight": args.aim_weight, "--arch": args.arch}
    foreign = ("--backbone", "--classes") if args.task == "distance" else ("--loss", "--aim-weight", "--arch")
    if args.task == "distance" and args.arch == "published":
        foreign += ("--loss", "--aim-weight")
    wrong = [name for name in foreign if given[name] is not None]
    if wrong:
        what = "the published CNN" if args.task == "distance" and args.arch == "published" else f"the {args.task} task"
        raise ValueError(f"{', '.join(wrong)}: not an option of {what} (cuav train {args.task} --help)")
    check_output("out", args.out, folder=False)  # before the training, not after it
    if args.log:
        check_output("log", args.log, folder=False)
    summary = train_model(args.task, [Path(d) for d in args.data], Path(args.out),
                          backbone=args.backbone or "mobilenet_v3_small", input_size=args.input_size,
                          classes=args.classes or 2, arch=args.arch or "ours", loss=args.loss,
                          aim_weight=args.aim_weight, width=args.width, blocks=args.blocks,
                          epochs=args.epochs, batch_size=args.batch_size, lr=args.lr,
                          weight_decay=args.weight_decay, seed=args.seed, log=Path(args.log) if args.log else None,
                          init=Path(args.init) if args.init else None, hue_p=args.hue_p,
                          mixup=args.mixup, threads=args.threads, rescale_p=args.rescale_p,
                          rescale_min=args.rescale_min, pixel_scale=True if args.pixel_scale else None,
                          quantize=args.quantize, mirror_p=args.mirror_p, type_weight=args.type_weight,
                          command=command_line(args))
    print(json.dumps({k: v for k, v in summary.items() if k != "history"}, indent=2))
    print(f"wrote {args.out}")
    return 0


def add_train_parser(sub: argparse._SubParsersAction) -> argparse._SubParsersAction:
    """``cuav train payload|distance ...``; returns the ``train`` sub-commands so others (policy) can join."""
    train = sub.add_parser("train", help="train the payload classifier, a distance regressor or a chase policy")
    what = train.add_subparsers(dest="task", required=True)
    tr = argparse.ArgumentParser(add_help=False)  # the options payload and distance share
    tr.add_argument("--data", required=True, nargs="+", help="dataset folder(s) (cuav dataset generate); "
                                                               "several are joined, each sequence kept whole")
    tr.add_argument("--out", required=True, help="checkpoint file to write")
    tr.add_argument("--backbone", default=None, help="payload: torchvision backbone (default mobilenet_v3_small)")
    tr.add_argument("--input-size", type=int, default=None,
                    help="square input side (px); default: payload 64, distance (ours) 48")
    tr.add_argument("--classes", type=int, default=None, choices=(2, 3),
                    help="payload: 2 or 3 (none/attached/hanging; default 2)")
    tr.add_argument("--arch", default=None, choices=("ours", "published"),
                    help="distance: our model (default) or the published CNN")
    tr.add_argument("--loss", default=None, choices=("nll", "beta_nll", "huber", "mse"),
                    help="distance (ours) loss (default: the DistanceConfig default)")
    tr.add_argument("--aim-weight", type=float, default=None,
                    help="distance (ours): weight of the aim-point head's loss (0: no aim head; default: the "
                         "DistanceConfig default)")
    tr.add_argument("--width", type=int, default=None,
                    help="distance (ours): channels of the last conv block (default: the DistanceConfig default, 32)")
    tr.add_argument("--blocks", type=int, default=None,
                    help="distance (ours): conv blocks, each halving the map (default: the DistanceConfig default, 3)")
    tr.add_argument("--epochs", type=int, default=20)
    tr.add_argument("--batch-size", type=int, default=128)
    tr.add_argument("--lr", type=float, default=2e-3)
    tr.add_argument("--weight-decay", type=float, default=None,
                    help="AdamW's decoupled weight decay (default: the TrainConfig default, 1e-4)")
    tr.add_argument("--seed", type=int, default=0)
    tr.add_argument("--hue-p", type=float, default=0.0,
                    help="chance of rotating a training crop's hue by a random angle (colour invariance; default 0)")
    tr.add_argument("--rescale-p", type=float, default=0.0,
                    help="chance of downsampling a training crop as a camera with fewer pixels per radian would "
                         "see it, its focal-normalised geometry kept (resolution invariance; default 0)")
    tr.add_argument("--rescale-min", type=float, default=0.5,
                    help="smallest scale of --rescale-p, drawn log-uniform in [it, 1] (default 0.5)")
    tr.add_argument("--mirror-p", type=float, default=0.0,
                    help="distance: chance of mirroring a training scene left-right, its box geometry and aim "
                         "point with it (default 0)")
    tr.add_argument("--pixel-scale", action="store_true",
                    help="distance (ours): also feed the crop's pixels per radian, so that with --rescale-p the net "
                         "learns what a lower-resolution camera's blur means (DistanceConfig.pixel_scale)")
    tr.add_argument("--type-weight", type=float, default=None,
                    help="payload, distance (ours): weight of an auxiliary drone-type loss, which adds a type head "
                         "(default: none; a payload --init without one gains it)")
    tr.add_argument("--mixup", type=float, default=0.0,
                    help="payload: mixup's Beta(a, a) parameter a, blending each training batch with a shuffled "
                         "copy of itself (default 0: off)")
    tr.add_argument("--quantize", default="none", choices=("none", "x86", "qnnpack"),
                    help="payload: quantization-aware training for this int8 engine (x86: Intel/AMD, qnnpack: ARM), "
                         "saved as an int8 classifier; give the float classifier to start from with --init")
    tr.add_argument("--threads", type=int, default=2,
                    help="torch CPU threads (default 2; 1 lets two runs share two cores without contention)")
    tr.add_argument("--log", help="CSV file of per-epoch losses")
    tr.add_argument("--init", help="start from this checkpoint's weights (fine-tuning); its architecture must be "
                                   "the one requested, except that a payload checkpoint's input size may differ "
                                   "from --input-size (fine-tuning to another resolution)")
    for task, text in (("payload", "the payload classifier (loaded / unloaded, or none / attached / hanging)"),
                       ("distance", "a distance regressor (ours or the published CNN)")):
        what.add_parser(task, parents=[tr], help=text).set_defaults(func=_cmd_train)
    return what
