"""The shipped learned models behind the pipeline's protocols (payload belief, range).

``LearnedPayload.prob_loaded(patch)`` and ``LearnedDistance.estimate(det, patch, intr)``
take an :class:`~perception.types.ImagePatch` (a full-resolution region of the frame around
the detection; :func:`patch_from_frame` cuts one from a whole frame) and run the same
preprocessing the models were trained with. By default each
model runs as a frozen graph (:mod:`perception.frozen`: the same outputs, less time per crop);
``frozen=False`` runs the eager module. The frozen graph is a copy made at construction: later
changes to ``.model`` do not reach it.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import torch

from perception.camera_model import Intrinsics
from perception.checkpoints import load_distance, load_payload, read_checkpoint
from perception.data import clipped_patch_region, patch_region  # noqa: F401  (patch_region: re-exported, part of this API)
from perception.frozen import freeze_distance, freeze_payload
from perception.inputs import aim_from_offsets, geometry_tensor, images_to_tensor, payload_patch, ranging_patch
from perception.payload.quantized import engine_available
from perception.types import Box, Detection, ImagePatch, check_box
from perception.validation import check_number

WEIGHTS_DIR = Path(__file__).resolve().parent / "weights"
DEFAULT_PAYLOAD = WEIGHTS_DIR / "payload.pt"  # int8 (x86 engine)
FLOAT_PAYLOAD = WEIGHTS_DIR / "payload_float.pt"  # the float classifier it was fine-tuned from
DEFAULT_DISTANCE = WEIGHTS_DIR / "distance.pt"
DEFAULT_BASELINE = WEIGHTS_DIR / "published_distance.pt"  # the published CNN, for evaluations only


def default_payload() -> Path:
    """The shipped classifier to run here: the int8 one where this torch build has its engine, else
    the float one it was fine-tuned from (a warning says so)."""
    engine = read_checkpoint(DEFAULT_PAYLOAD, "payload")["config"].get("quantize", "none")
    if engine == "none" or engine_available(engine):
        return DEFAULT_PAYLOAD
    warnings.warn(f"the shipped int8 payload classifier needs torch's {engine!r} quantized engine, which this "
                  f"build lacks; running the float classifier {FLOAT_PAYLOAD.name} (slower, same training)",
                  stacklevel=2)
    return FLOAT_PAYLOAD


def patch_from_frame(frame: np.ndarray, box: Box) -> ImagePatch:
    """The :class:`ImagePatch` the learned models need for a detection ``box`` (full-frame pixels) in a
    whole camera ``frame`` (RGB uint8, (H, W, 3); convert OpenCV's BGR first): the region of
    :func:`patch_region` clipped to the frame, as the simulator renders it."""
    if not isinstance(frame, np.ndarray) or frame.ndim != 3:
        got = f"shape {frame.shape}" if isinstance(frame, np.ndarray) else type(frame).__name__
        raise ValueError(f"frame: {got} is not allowed; expected a numpy uint8 array (H, W, 3), RGB")
    box = check_box("box", box)
    h, w = frame.shape[:2]
    x0, y0, x1, y1 = clipped_patch_region(box, w, h)
    return ImagePatch(frame[y0:y1, x0:x1], float(x0), float(y0), box)


def _model_patch(name: str, patch: object) -> ImagePatch:
    """``patch`` cut to :func:`patch_region` of its box, so that the models see the same pixels however
    much margin the caller gave (a whole frame, say) and the resampling grid of a long-focal camera
    does not move with it."""
    if not isinstance(patch, ImagePatch):
        raise ValueError(f"{name}: {type(patch).__name__} is not allowed; expected an ImagePatch "
                         "(frame region + its origin + the detection box; patch_from_frame makes one)")
    h, w = patch.pixels.shape[:2]
    ix0, iy0, ix1, iy1 = clipped_patch_region(patch.box_in_patch, w, h)
    if (ix0, iy0, ix1, iy1) == (0, 0, w, h):
        return patch
    return ImagePatch(patch.pixels[iy0:iy1, ix0:ix1], patch.x0 + ix0, patch.y0 + iy0, patch.box)


def _check_threads(threads: object) -> int:
    # one crop at a time: more intra-op threads only add synchronisation, and on a busy
    # 2-core machine spinning OpenMP workers slow a 4 ms inference down a hundredfold
    check_number("threads", threads, ge=1, le=1024, integer=True)
    torch.set_num_threads(int(threads))  # type: ignore[arg-type]
    return int(threads)  # type: ignore[arg-type]


class LearnedPayload:
    """Calibrated P(loaded) from the payload classifier (``threads``: torch CPU threads, process-wide;
    ``frozen``: run the frozen graph rather than the eager module)."""

    def __init__(self, weights: Path | str | None = None, threads: int = 1, frozen: bool = True):
        _check_threads(threads)
        self.model = load_payload(Path(weights) if weights is not None else default_payload())
        self._prob_loaded = freeze_payload(self.model) if frozen else self.model.prob_loaded

    def prob_loaded(self, crop: ImagePatch) -> float:
        """P(loaded) in [0, 1] for the target in ``crop`` (an :class:`ImagePatch` around its box)."""
        patch = _model_patch("crop", crop)
        x = images_to_tensor([payload_patch(patch.pixels, patch.box_in_patch, self.model.cfg)])
        with torch.no_grad():
            return float(self._prob_loaded(x)[0])


class LearnedDistance:
    """Range and its 1-sigma (m) from our distance regressor; falls back to nothing: a
    detection without a patch raises (the pipeline always renders one in learned mode).
    ``frozen``: run the frozen graph rather than the eager module."""

    def __init__(self, weights: Path | str | None = None, threads: int = 1, frozen: bool = True):
        _check_threads(threads)
        self.model = load_distance(Path(weights) if weights is not None else DEFAULT_DISTANCE)
        self._heads = freeze_distance(self.model) if frozen else self._eager_heads

    def _eager_heads(self, x: torch.Tensor, g: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None]:
        out = self.model.forward_all(x, g)
        return out.mu, out.log_var, out.aim

    def estimate(self, det: Detection, crop: ImagePatch | None, intr: Intrinsics) -> tuple[float, float]:
        """Range and its 1-sigma (m) for ``det`` seen by a camera ``intr``; ``crop`` is its :class:`ImagePatch`."""
        rng_m, sigma_m, _ = self.estimate_aimed(det, crop, intr)
        return rng_m, sigma_m

    def estimate_aimed(self, det: Detection, crop: ImagePatch | None, intr: Intrinsics
                       ) -> tuple[float, float, tuple[float, float]]:
        """Range, its 1-sigma (m) and the aim pixel (u, v): the aim head's estimate of where the
        target's centre of mass images, or the box centre for a regressor without one."""
        if not isinstance(det, Detection):
            raise ValueError(f"det: {type(det).__name__} is not allowed; expected a Detection")
        if not isinstance(intr, Intrinsics):
            raise ValueError(f"intr: {type(intr).__name__} is not allowed; expected an Intrinsics")
        patch = _model_patch("crop", crop)
        if max(abs(a - b) for a, b in zip(det.box, patch.box, strict=True)) > 1e-3:
            raise ValueError(f"crop.box: {patch.box} is not allowed; it must be the detection's box {det.box} "
                             "(the crop is cut around the box the range is for)")
        pixels, crop_fx = ranging_patch(patch.pixels, patch.box_in_patch, intr.fx, self.model)
        x = images_to_tensor([pixels])
        g = geometry_tensor([det.box], [intr.fx], [intr.width], [intr.height], [crop_fx], [intr.cx], [intr.cy])
        with torch.no_grad():
            mu, log_var, offsets = self._heads(x, g)
            d, sigma = self.model.to_metres(mu, log_var)
        aim = det.center if offsets is None else tuple(aim_from_offsets([det.box], offsets.numpy())[0].tolist())
        return float(d[0]), float(sigma[0]), (float(aim[0]), float(aim[1]))
