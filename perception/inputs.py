"""Network inputs from an image and a box, the same at training and at run time."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import cv2
import numpy as np
import torch

from perception.data import clipped_patch_region, cut, resample_crop, resampled_fx, square_region, to_tensor_layout
from perception.distance.models import PUBLISHED_INPUT, DistanceConfig, geometry_features
from perception.payload.models import ClassifierConfig

if TYPE_CHECKING:
    from perception.distance.ensemble import RangeNet

Box = Sequence[float]


def payload_patch(image: np.ndarray, box: Box, cfg: ClassifierConfig) -> np.ndarray:
    """Square context crop around ``box`` (image pixels), bilinear, (S, S, 3) uint8."""
    return cut(image, square_region(box, cfg.context), (cfg.input_size, cfg.input_size), cv2.INTER_LINEAR)


def distance_patch(image: np.ndarray, box: Box, cfg: DistanceConfig) -> np.ndarray:
    """Square context crop around ``box`` for :class:`DistanceNet`, (S, S, 3) uint8."""
    return cut(image, square_region(box, cfg.context), (cfg.input_size, cfg.input_size), cv2.INTER_LINEAR)


CANONICAL_SLACK = 1.01
"""A camera within 1 % of the training camera's focal length is taken as that camera (no resampling)."""


def canonical_crop(image: np.ndarray, box: Box, fx: float, canonical_fx: float | None
                   ) -> tuple[np.ndarray, Box]:
    """``image`` and ``box`` as the training camera (focal length ``canonical_fx`` px) would have
    imaged them, for a camera with focal length ``fx``.

    The box geometry the regressor reads is focal-normalised, but its crop is not: a camera with a
    longer fx shows a box of the same angular size with more pixels, more detail than any training
    crop had, and the net ranged such boxes short (the flight camera, README). Area-resampling the
    crop by canonical_fx / fx gives it the training camera's pixels per radian (the "canonical
    camera" of metric depth estimation, e.g. Metric3D, Yin et al., ICCV 2023). A camera with a
    shorter fx is left alone: detail it never had cannot be restored; a net built with
    ``pixel_scale`` is told the crop's pixels per radian instead. None: no resampling."""
    if canonical_fx is None or fx <= canonical_fx * CANONICAL_SLACK:
        return image, box
    return resample_crop(image, box, canonical_fx / fx)


def ranging_patch(image: np.ndarray, box: Box, fx: float, net: RangeNet) -> tuple[np.ndarray, float]:
    """The patch ``net`` ranges for ``box`` in ``image`` of a camera with focal length ``fx`` (px):
    :func:`canonical_crop` to the net's training camera, then :func:`distance_patch`; and the pixels
    per radian of the crop it was cut from (``crop_fx`` of :func:`geometry_tensor`)."""
    if net.canonical_fx is not None and fx > net.canonical_fx * CANONICAL_SLACK:
        # the resampling grid starts at the image's corner: cut the image to the box's own region
        # first, so that the pixels do not depend on how much margin the crop came with
        x0, y0, x1, y1 = clipped_patch_region(box, image.shape[1], image.shape[0])
        image, box = image[y0:y1, x0:x1], (box[0] - x0, box[1] - y0, box[2] - x0, box[3] - y0)
    resampled, box_out = canonical_crop(image, box, fx, net.canonical_fx)
    return distance_patch(resampled, box_out, net.cfg), resampled_fx(fx, image, resampled)


def published_patch(image: np.ndarray, box: Box) -> np.ndarray:
    """The box itself resized (bicubic) to 80 x 150 (rows x cols), as published."""
    rows, cols = PUBLISHED_INPUT
    return cut(image, tuple(box), (cols, rows), cv2.INTER_CUBIC)


def images_to_tensor(patches: Sequence[np.ndarray]) -> torch.Tensor:
    """A list of (H, W, 3) uint8 patches -> (N, 3, H, W) float tensor in [0, 1]."""
    return torch.from_numpy(to_tensor_layout(np.stack(patches)))


def geometry_tensor(boxes_full: Sequence[Box], fx: Sequence[float], width: Sequence[float],
                    height: Sequence[float], crop_fx: Sequence[float] | None = None,
                    cx: Sequence[float] | None = None, cy: Sequence[float] | None = None) -> torch.Tensor:
    """:func:`geometry_features` for full-resolution boxes of cameras (fx, W, H) with their principal
    points (``cx``, ``cy``; default the image centre, W/2 and H/2, as in every simulated camera).
    ``crop_fx``: pixels per radian of each crop the net sees, when it was resampled (default: fx)."""
    def t(values: Sequence[float]) -> torch.Tensor:
        return torch.tensor(np.asarray(values, dtype=np.float32))

    b, f, w, h = t(boxes_full), t(fx), t(width), t(height)
    cf = None if crop_fx is None else t(crop_fx)
    if cx is None and cy is None:  # the features as the nets were trained: edges at 2 cx, 2 cy
        return geometry_features(b, f, w / 2, h / 2, cf)
    px = w / 2 if cx is None else t(cx)
    py = h / 2 if cy is None else t(cy)
    return geometry_features(b, f, px, py, cf, w, h)


def aim_from_offsets(boxes_full: Sequence[Box], offsets: np.ndarray) -> np.ndarray:
    """(N, 2) aim pixels (u, v) from boxes and the aim head's offsets (du / w, dv / h) from their centres."""
    b = np.asarray(boxes_full, dtype=np.float64).reshape(-1, 4)
    o = np.asarray(offsets, dtype=np.float64).reshape(-1, 2)
    w, h = b[:, 2] - b[:, 0], b[:, 3] - b[:, 1]
    return np.stack([0.5 * (b[:, 0] + b[:, 2]) + o[:, 0] * w, 0.5 * (b[:, 1] + b[:, 3]) + o[:, 1] * h], axis=1)
