"""Checkpoints that load without executing code and say clearly what they contain.

A checkpoint is a plain dict of tensors and primitives saved with ``torch.save`` and read
with ``torch.load(..., weights_only=True)``: ``{"format", "kind", "config", "state_dict",
"meta"}``. Loading checks the kind and rebuilds the architecture from ``config`` before
loading the weights, so a mismatch is reported as such, not as a shape error deep in torch.
Weights may be stored as float16 (:func:`store_float16`, to halve a shipped file); they load
into the float32 network, which computes in float32 as before.
"""

from __future__ import annotations

import dataclasses
import warnings
from collections import OrderedDict
from pathlib import Path
from typing import Any

import torch
from torch import nn

from perception.distance.ensemble import DistanceEnsemble, RangeNet
from perception.distance.models import DistanceConfig, DistanceNet, PublishedDistanceCNN, check_canonical_fx
from perception.distance.sigma_scale import SigmaScale
from perception.payload.models import ClassifierConfig, PayloadNet

FORMAT = "cuav-perception/1"
KINDS = ("payload", "distance", "published_distance")


def save_checkpoint(path: Path, kind: str, model: nn.Module, config: dict[str, Any], meta: dict[str, Any]) -> None:
    """Write ``model`` (weights as float32 tensors) with its architecture and metadata."""
    if kind not in KINDS:
        raise ValueError(f"kind: {kind!r} is not allowed; choose one of {list(KINDS)}")
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    raw = model.state_dict()
    # an int8 module's state also holds a dtype and a (weight, bias) tuple per linear layer, kept as they
    # are, and its loader reads the module versions in the state's _metadata, kept with it
    state = OrderedDict((k, v.detach().cpu().contiguous() if isinstance(v, torch.Tensor) else v)
                        for k, v in raw.items())
    state._metadata = getattr(raw, "_metadata", None)  # type: ignore[attr-defined]
    torch.save({"format": FORMAT, "kind": kind, "config": config, "state_dict": state, "meta": meta}, str(path))


def store_float16(src: Path, dst: Path, kind: str) -> dict[str, Any]:
    """Rewrite the ``kind`` checkpoint ``src`` as ``dst`` with its float32 tensors stored as float16
    (integer buffers unchanged); ``meta["storage"]`` records it. Returns the new checkpoint's meta."""
    ckpt = read_checkpoint(src, kind)
    if ckpt.get("meta", {}).get("storage", "").startswith("float16"):
        raise ValueError(f"weights: {str(src)!r} is already stored as float16")
    if ckpt["config"].get("quantize", "none") != "none":
        raise ValueError(f"weights: {str(src)!r} is an int8 classifier; only float32 weights can be stored as float16")
    state = {k: v.half() if v.dtype == torch.float32 else v for k, v in ckpt["state_dict"].items()}
    meta = {**ckpt.get("meta", {}), "storage": f"float16, converted from float32 {Path(src).name}"}
    Path(dst).parent.mkdir(parents=True, exist_ok=True)
    torch.save({**ckpt, "state_dict": state, "meta": meta}, str(dst))
    return meta


def read_checkpoint(path: Path, kind: str) -> dict[str, Any]:
    """The checkpoint dict, checked to be a ``kind`` checkpoint of our format."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"weights: {str(path)!r} " + ("is a folder; expected a checkpoint file" if path.is_dir()
                                                        else "does not exist"))
    try:
        # int8 tensors (perception/payload/quantized.py) are rebuilt through torch APIs it marks deprecated for
        # later releases; they work in the pinned torch, and the warnings would only alarm a user loading weights
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="TypedStorage is deprecated", category=UserWarning)
            warnings.filterwarnings("ignore", message=".*quantized tensor creation functions", category=UserWarning)
            # a plain pickle (not torch.save) is refused below with the reason; torch's note on its protocol is noise
            warnings.filterwarnings("ignore", message="Detected pickle protocol", category=UserWarning)
            ckpt = torch.load(str(path), map_location="cpu", weights_only=True)
    except Exception as err:  # pickle/format errors: not a checkpoint we can trust
        raise ValueError(f"weights: {str(path)!r} is not a loadable checkpoint ({_load_failure(err)}); checkpoints "
                         "are read as plain tensors (torch.load with weights_only=True), never as code") from None
    if not isinstance(ckpt, dict) or ckpt.get("format") != FORMAT:
        raise ValueError(f"weights: {str(path)!r} is not a {FORMAT} checkpoint")
    if ckpt.get("kind") != kind:
        raise ValueError(f"weights: {str(path)!r} holds a {ckpt.get('kind')!r} model; expected a {kind!r} model")
    return ckpt


def _load_failure(err: Exception) -> str:
    """The reason of a failed ``torch.load``, without torch's advice to retry with weights_only=False
    (which would run whatever code the file holds)."""
    text = str(err)
    if "WeightsUnpickler error:" in text:  # torch's message wraps the reason in paragraphs of advice
        reason = text.split("WeightsUnpickler error:", 1)[1].strip().split("\n\n")[0].split(". Please")[0].strip()
        return f"not a file of plain tensors: {reason}" if reason else "not a file of plain tensors"
    return f"{type(err).__name__}: {text.splitlines()[0] if text else ''}"


def _load_state(model: nn.Module, ckpt: dict[str, Any], path: Path) -> nn.Module:
    try:
        model.load_state_dict(ckpt["state_dict"])
    except RuntimeError as err:
        first = str(err).splitlines()[0]
        raise ValueError(f"weights: {str(path)!r} does not match the architecture {ckpt['config']}: {first}") from None
    return model.eval()


def load_payload(path: Path, expect: ClassifierConfig | None = None, *,
                 any_input_size: bool = False, without_type_head: bool = False) -> PayloadNet:
    """A trained :class:`PayloadNet`; with ``expect``, ValueError unless the checkpoint's
    architecture is exactly that one. ``any_input_size``: the input side may differ from
    ``expect``'s (every factory backbone ends in adaptive pooling, so the weights fit any input
    size); the network returned keeps the checkpoint's own ``input_size``. ``without_type_head``:
    the checkpoint may lack the drone-type head ``expect`` has (fine-tuning adds it,
    :func:`~perception.payload.models.add_type_outputs`)."""
    ckpt = read_checkpoint(path, "payload")
    cfg = ClassifierConfig.from_dict(ckpt["config"])
    if expect is not None:  # flip averaging is how the weights are read, not what they are
        expect = dataclasses.replace(expect, flip_average=cfg.flip_average)
    if expect is not None and any_input_size:
        expect = dataclasses.replace(expect, input_size=cfg.input_size)
    # the type loss's weight is not the architecture; ``without_type_head``: the head ``expect`` has may be missing
    if expect is not None and (expect.n_types == cfg.n_types or (without_type_head and not cfg.n_types)):
        expect = dataclasses.replace(expect, type_weight=cfg.type_weight)
    if expect is not None and cfg != expect:
        def name(c: ClassifierConfig) -> str:
            return (f"{c.backbone} at {c.input_size} px with {c.num_classes} classes"
                    + (" and a drone-type head" if c.n_types else "")
                    + ("" if c.quantize == "none" else f", int8 ({c.quantize})"))
        raise ValueError(f"weights: {str(path)!r} is a {name(cfg)}; the requested architecture is {name(expect)}")
    net = PayloadNet.int8(cfg) if cfg.quantize != "none" else PayloadNet(cfg)
    return _load_state(net, ckpt, path)  # type: ignore[return-value]


def load_distance(path: Path, expect: DistanceConfig | None = None) -> RangeNet:
    """A trained :class:`DistanceNet`, or a :class:`DistanceEnsemble` for a checkpoint written by
    :func:`save_distance_ensemble` (see :func:`load_payload` for ``expect``; an ensemble never
    matches an ``expect``: fine-tuning starts from one network)."""
    ckpt = read_checkpoint(path, "distance")
    raw = dict(ckpt["config"])
    members = raw.pop("members", 1)
    sigma_scale = raw.pop("sigma_scale", 1.0)  # written by save_calibrated_distance
    canonical_fx = raw.pop("canonical_fx", None)  # written by training or save_with_canonical_fx; older: None
    # checkpoints written before the ``spatial`` / ``border`` options existed hold networks without them
    cfg = DistanceConfig.from_dict({"spatial": False, "border": False, **raw})
    if expect is not None and members != 1:
        raise ValueError(f"weights: {str(path)!r} is an ensemble of {members} regressors; the requested "
                         "architecture is one regressor (fine-tune one of its members: "
                         f"python scripts/split_distance.py {str(path)} --out-dir DIR writes them)")
    if expect is not None and cfg != expect:
        raise ValueError(f"weights: {str(path)!r} has architecture {cfg.to_dict()}; requested {expect.to_dict()}")
    model = (DistanceNet(cfg, sigma_scale, canonical_fx) if members == 1
             else DistanceEnsemble(cfg, members, sigma_scale, canonical_fx))
    return _load_state(model, ckpt, path)  # type: ignore[return-value]


def save_with_canonical_fx(src: Path, dst: Path, fx: float, provenance: dict[str, Any]) -> dict[str, Any]:
    """Write the distance checkpoint ``src`` as ``dst`` with ``config["canonical_fx"] = fx``: the
    focal length (px) of the camera its network was trained on (the weights are unchanged; see
    :class:`~perception.distance.models.DistanceNet`). ``provenance`` (command, data) goes to
    ``meta["canonical_fx"]``. Returns the new meta."""
    fx = check_canonical_fx(fx)  # type: ignore[assignment]
    return _rewrite(read_checkpoint(src, "distance"), dst, {"canonical_fx": fx},
                    {"canonical_fx": {"fx": fx, **provenance}})


def save_with_flip_average(src: Path, dst: Path, on: bool, provenance: dict[str, Any]) -> dict[str, Any]:
    """Write the payload checkpoint ``src`` as ``dst`` with ``config["flip_average"] = on``
    (:class:`~perception.payload.models.ClassifierConfig`; the weights are unchanged); ``provenance``
    goes to ``meta["flip_average"]``. Returns the new meta."""
    ckpt = read_checkpoint(src, "payload")
    ClassifierConfig.from_dict({**ckpt["config"], "flip_average": on})  # a named error for a bad value
    return _rewrite(ckpt, dst, {"flip_average": on}, {"flip_average": {"on": on, **provenance}})


def _rewrite(ckpt: dict[str, Any], dst: Path, config: dict[str, Any], meta: dict[str, Any]) -> dict[str, Any]:
    """Write the checkpoint ``ckpt`` as ``dst`` with ``config`` and ``meta`` merged into its own
    (the weights unchanged); returns the new meta."""
    new_meta = {**ckpt.get("meta", {}), **meta}
    Path(dst).parent.mkdir(parents=True, exist_ok=True)
    torch.save({**ckpt, "config": {**ckpt["config"], **config}, "meta": new_meta}, str(dst))
    return new_meta


def save_calibrated_distance(src: Path, dst: Path, sigma_scale: float | SigmaScale,
                             calibration: dict[str, Any]) -> dict[str, Any]:
    """Write the distance checkpoint ``src`` as ``dst`` with its sigma multiplied by ``sigma_scale``
    (one number or per box-width bin; ``config["sigma_scale"]``; the weights are unchanged) and
    ``calibration`` (how the scale was fitted: command, data, coverage before and after) in
    ``meta["calibration"]``. ``src`` must be uncalibrated: a scale is fitted to the sigma as
    trained. Returns the new meta."""
    ckpt = read_checkpoint(src, "distance")
    if "sigma_scale" in ckpt["config"]:
        raise ValueError(f"weights: {str(src)!r} is already calibrated (sigma_scale "
                         f"{SigmaScale.parse(ckpt['config']['sigma_scale']).describe()}); calibrate the "
                         "uncalibrated checkpoint")
    scale = SigmaScale.parse(sigma_scale).to_config()
    return _rewrite(ckpt, dst, {"sigma_scale": scale}, {"calibration": {"sigma_scale": scale, **calibration}})


def save_distance_ensemble(members: list[Path], out: Path, command: str) -> dict[str, Any]:
    """Write the distance checkpoints ``members`` (one architecture, e.g. different seeds) as one
    ensemble checkpoint; its meta keeps each member's meta, and sums their training time."""
    if len(members) < 2:
        raise ValueError(f"members: {len(members)} given; an ensemble needs at least 2 checkpoints")
    nets = [load_distance(Path(p)) for p in members]
    if any(isinstance(n, DistanceEnsemble) for n in nets):
        raise ValueError("members: an ensemble checkpoint was given; combine single regressors")
    ens = DistanceEnsemble.of(nets)  # type: ignore[arg-type]
    metas = [checkpoint_meta(Path(p), "distance") for p in members]
    meta = {**metas[0], "command": command, "seed": ", ".join(str(m.get("seed")) for m in metas),
            "train_seconds": sum(float(m.get("train_seconds", 0.0)) for m in metas),
            "epochs_run": ", ".join(str(m.get("epochs_run")) for m in metas),
            "members": [{"weights": str(p), **m} for p, m in zip(members, metas, strict=True)]}
    focal = {} if ens.canonical_fx is None else {"canonical_fx": ens.canonical_fx}
    save_checkpoint(out, "distance", ens, {**ens.cfg.to_dict(), "members": len(nets), **focal}, meta)
    return meta


def save_distance_member(src: Path, index: int, out: Path, command: str) -> dict[str, Any]:
    """Write member ``index`` of the ensemble checkpoint ``src`` as a single-regressor checkpoint
    ``out``, so that it can be fine-tuned (``cuav train distance --init``) or evaluated alone. Its
    meta is the member's own (training command, data, seed) with ``split_from``; it keeps the
    ensemble's training camera (``canonical_fx``) but not its sigma scale, which was fitted to the
    combined sigma (an uncalibrated member is what :func:`save_distance_ensemble` combines)."""
    ens = load_distance(Path(src))
    if not isinstance(ens, DistanceEnsemble):
        raise ValueError(f"weights: {str(src)!r} is a single regressor, not an ensemble; nothing to split")
    n = len(ens.members)
    if isinstance(index, bool) or not isinstance(index, int) or not 0 <= index < n:
        raise ValueError(f"member: {index!r} is not allowed; {str(src)!r} has members 0 to {n - 1}")
    net = DistanceNet(ens.cfg, canonical_fx=ens.canonical_fx)
    net.load_state_dict(ens.members[index].state_dict())
    src_meta = checkpoint_meta(Path(src), "distance")
    members_meta = src_meta.get("members") or []
    own = dict(members_meta[index]) if index < len(members_meta) else {}
    own.pop("weights", None)
    meta = {**own, "split_from": {"weights": str(src), "member": index, "of": n, "command": command}}
    focal = {} if net.canonical_fx is None else {"canonical_fx": net.canonical_fx}
    save_checkpoint(out, "distance", net, {**ens.cfg.to_dict(), **focal}, meta)
    return meta


def load_published_distance(path: Path) -> PublishedDistanceCNN:
    """A trained published-architecture distance CNN."""
    ckpt = read_checkpoint(path, "published_distance")
    return _load_state(PublishedDistanceCNN(bool(ckpt["config"].get("with_box_size", True))), ckpt, path)  # type: ignore[return-value]


def checkpoint_meta(path: Path, kind: str) -> dict[str, Any]:
    """The metadata (training command, data, seed, metrics) stored with a checkpoint."""
    return dict(read_checkpoint(path, kind).get("meta", {}))
