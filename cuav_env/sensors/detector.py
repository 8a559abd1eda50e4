"""Detector model: ground-truth boxes -> what a real object detector would report.

A simulator's exact boxes hide what a YOLO-class detector really does to a small drone: the
box jitters (more for bigger boxes, never less than a fraction of a pixel), small or
occluded targets are missed, and birds / clutter give false alarms with lower confidence.
:class:`DetectorModel` draws all of that from a :class:`DetectorConfig`, with every random
number taken from the ``numpy.random.Generator`` passed in (same generator state -> same
detections).

Detection probability of a target whose box is ``w`` pixels wide (the documented curve,
:func:`pd_curve`)::

    p(w) = p_max / (1 + exp(-(w - w50_px) / k_px))        (k_px = 0: a step at w50_px)

then multiplied by the visibility factor ``clip((v - v_min) / (1 - v_min), 0, 1) **
occlusion_exponent`` for a visible fraction ``v`` (no pixels visible -> never detected) and
by ``truncated_factor`` when the target is cut by the image border.

The ``default`` preset is our assumption for a YOLO-v7-class detector run on 1080p frames:
about half the targets detected at 7 px width, 85 % at 10 px, ``p_max`` 0.97 for large ones;
box jitter of 3 % (centre) and 5 % (size) of the box; 0.05 false alarms per frame. These
are modelling choices to be replaced by measured values (see ``scripts/plot_detector_model.py``
for the curves), not measurements.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from scipy.special import betaincinv

from perception.types import Box, Detection
from perception.validation import Config, ConfigError, option

__all__ = ["DetectorConfig", "DetectorModel", "TruthBox", "pd_curve"]


@dataclass(frozen=True)
class TruthBox:
    """One target as the camera sees it: its id, exact box, and how much of it is visible.

    ``box`` = (x0, y0, x1, y1) in full-resolution pixels (clipped to the image by the camera);
    ``visible_fraction`` in [0, 1] = visible pixels / pixels it would cover unoccluded;
    ``truncated`` = the box is cut by the image border.
    """

    truth_id: int
    box: Box
    visible_fraction: float = 1.0
    truncated: bool = False

    def __post_init__(self) -> None:
        if len(self.box) != 4 or not all(isinstance(v, int | float) and math.isfinite(v) for v in self.box):
            raise ValueError(f"box: {self.box!r} must be four finite numbers (x0, y0, x1, y1)")
        x0, y0, x1, y1 = self.box
        if not (x1 > x0 and y1 > y0):
            raise ValueError(f"box: {self.box!r} is empty; allowed: x0 < x1 and y0 < y1")
        v = self.visible_fraction
        if isinstance(v, bool) or not isinstance(v, int | float) or not 0.0 <= v <= 1.0:
            raise ValueError(f"visible_fraction: {v!r} must be a number in [0, 1]")

    @property
    def width(self) -> float:
        """Box width in pixels."""
        return self.box[2] - self.box[0]

    @property
    def height(self) -> float:
        """Box height in pixels."""
        return self.box[3] - self.box[1]


@dataclass(frozen=True)
class DetectorConfig(Config):
    """Parameters of the detector model (pixels are full-resolution image pixels)."""

    p_max: float = option(0.97, ge=0.0, le=1.0,
                          doc="detection probability of a large, fully visible target")
    w50_px: float = option(7.0, ge=0.0, doc="box width at which p = p_max / 2 (px)")
    k_px: float = option(1.5, ge=0.0, doc="logistic width of the detection curve (px); 0 = step at w50_px")
    min_visible_fraction: float = option(0.15, ge=0.0, lt=1.0,
                                         doc="visible fraction at or below which the target is missed")
    occlusion_exponent: float = option(0.5, ge=0.0, doc="power of the visibility factor (0 = no effect)")
    truncated_factor: float = option(0.85, ge=0.0, le=1.0, doc="probability factor for truncated targets")
    jitter_center_frac: float = option(0.03, ge=0.0, le=1.0,
                                       doc="std of the centre error as a fraction of width/height")
    jitter_size_frac: float = option(0.05, ge=0.0, le=1.0,
                                     doc="std of the width/height error as a fraction of width/height")
    jitter_min_px: float = option(0.5, ge=0.0, doc="std floor (added in quadrature) for centre and size (px)")
    conf_small: float = option(0.35, ge=0.0, le=1.0, doc="mean confidence of a true detection of a tiny box")
    conf_large: float = option(0.88, ge=0.0, le=1.0, doc="mean confidence of a true detection of a large box")
    conf_scale_px: float = option(20.0, gt=0.0, doc="box width over which the mean confidence rises (px)")
    conf_concentration: float = option(12.0, gt=0.0,
                                       doc="Beta concentration a + b of true-detection confidence")
    fa_rate: float = option(0.05, ge=0.0, le=1000.0, doc="mean number of false alarms per frame (Poisson)")
    fa_width_px: float = option(10.0, gt=0.0, doc="median false-alarm box width (px, log-normal)")
    fa_width_sigma: float = option(0.5, ge=0.0, le=3.0, doc="log-std of the false-alarm box width")
    fa_aspect: float = option(1.4, gt=0.0, doc="median false-alarm width/height ratio (log-normal)")
    fa_aspect_sigma: float = option(0.3, ge=0.0, le=3.0, doc="log-std of the false-alarm aspect ratio")
    fa_conf_a: float = option(2.0, gt=0.0, doc="Beta a of false-alarm confidence")
    fa_conf_b: float = option(5.0, gt=0.0, doc="Beta b of false-alarm confidence (mean a / (a + b))")

    PRESETS = {
        "perfect": {
            "p_max": 1.0, "w50_px": 0.0, "k_px": 0.0, "min_visible_fraction": 0.0,
            "occlusion_exponent": 0.0, "truncated_factor": 1.0, "jitter_center_frac": 0.0,
            "jitter_size_frac": 0.0, "jitter_min_px": 0.0, "conf_small": 1.0, "conf_large": 1.0,
            "fa_rate": 0.0,
        },
        "default": {},
        "poor": {
            "p_max": 0.9, "w50_px": 12.0, "k_px": 3.0, "min_visible_fraction": 0.3,
            "occlusion_exponent": 1.5, "truncated_factor": 0.7, "jitter_center_frac": 0.08,
            "jitter_size_frac": 0.12, "jitter_min_px": 1.0,
            "conf_small": 0.25, "conf_large": 0.75, "conf_scale_px": 40.0, "conf_concentration": 8.0,
            "fa_rate": 0.5, "fa_width_px": 14.0, "fa_width_sigma": 0.7, "fa_conf_a": 2.0, "fa_conf_b": 4.0,
        },
    }

    def validate(self) -> None:
        """conf_large must be >= conf_small."""
        if self.conf_large < self.conf_small:
            raise ConfigError("conf_large",
                              f"{self.conf_large!r} must be >= conf_small ({self.conf_small!r})")


def pd_curve(width_px: ArrayLike, config: DetectorConfig | None = None) -> np.ndarray:
    """Detection probability of a fully visible, untruncated target vs its box width (px).

    ``p_max / (1 + exp(-(w - w50_px) / k_px))``; a step ``p_max * (w >= w50_px)`` when
    ``k_px == 0``. ``config`` defaults to the ``default`` preset. Returns an array (float64).
    """
    cfg = DetectorConfig.preset("default") if config is None else config
    w = np.asarray(width_px, dtype=np.float64)
    if cfg.k_px == 0.0:
        return np.where(w >= cfg.w50_px, cfg.p_max, 0.0)
    z = np.clip(-(w - cfg.w50_px) / cfg.k_px, -700.0, 700.0)
    return cfg.p_max / (1.0 + np.exp(z))


class DetectorModel:
    """Turns truth boxes into detections: jitter, misses, confidence and false alarms.

    ``config`` may be a :class:`DetectorConfig`, a preset name or a dict (validated).
    """

    def __init__(self, config: DetectorConfig | str | Mapping[str, Any] = "default"):
        if isinstance(config, str):
            config = DetectorConfig.preset(config, field="detector")
        elif isinstance(config, Mapping):
            config = DetectorConfig.from_dict(config, path="detector")
        elif not isinstance(config, DetectorConfig):
            raise ValueError(f"config: {config!r} not allowed; expected a DetectorConfig, a preset name "
                             f"{sorted(DetectorConfig.PRESETS)} or a dict")
        self.config: DetectorConfig = config

    # -- the model's pieces, public so plots and tests can use them ---------------------------

    def p_detect(self, truth: TruthBox) -> float:
        """Probability that ``truth`` is detected: :func:`pd_curve` times occlusion and truncation."""
        c = self.config
        v = truth.visible_fraction
        if v <= 0.0 or v <= c.min_visible_fraction:
            return 0.0
        vis = min(1.0, (v - c.min_visible_fraction) / (1.0 - c.min_visible_fraction)) ** c.occlusion_exponent
        p = float(pd_curve(truth.width, c)) * vis
        return p * c.truncated_factor if truth.truncated else p

    def jitter_sigma(self, width: float, height: float) -> tuple[float, float, float, float]:
        """Std (px) of the errors of centre x, centre y, width and height for a box of this size."""
        c = self.config
        m = c.jitter_min_px
        return (math.hypot(c.jitter_center_frac * width, m), math.hypot(c.jitter_center_frac * height, m),
                math.hypot(c.jitter_size_frac * width, m), math.hypot(c.jitter_size_frac * height, m))

    def mean_confidence(self, width: float, visible_fraction: float = 1.0) -> float:
        """Mean confidence of a true detection: rises from conf_small to conf_large with box width
        (``1 - exp(-w / conf_scale_px)``), scaled toward conf_small by occlusion."""
        c = self.config
        g = (1.0 - math.exp(-max(width, 0.0) / c.conf_scale_px)) * visible_fraction
        return c.conf_small + (c.conf_large - c.conf_small) * g

    # -- the model ------------------------------------------------------------------------

    def detect(
        self,
        truth: Sequence[TruthBox],
        t: float,
        image_size: tuple[int, int],
        rng: np.random.Generator,
        clutter: ArrayLike | None = None,
    ) -> list[Detection]:
        """Detections for one frame at time ``t`` (s), sorted by decreasing confidence.

        ``image_size`` = (W, H) in pixels; boxes are clipped to it. ``clutter`` (optional) is
        a non-negative weight map of any resolution covering the image (e.g. 1 on ground,
        trees and buildings, 0.2 on sky) from which false-alarm centres are drawn; uniform
        without it. The same generator state gives the same detections; the number of
        draws per truth box does not depend on whether it is detected.
        """
        if len(image_size) != 2 or not all(isinstance(s, int | np.integer) and s > 0 for s in image_size):
            raise ValueError(f"image_size: {image_size!r} must be two positive integers (W, H)")
        if not isinstance(rng, np.random.Generator):
            raise ValueError(f"rng: expected a numpy.random.Generator, got {type(rng).__name__}")
        if not math.isfinite(t):
            raise ValueError(f"t: {t!r} must be finite (seconds)")
        for i, tb in enumerate(truth):
            if not isinstance(tb, TruthBox):
                raise ValueError(f"truth[{i}]: expected a TruthBox, got {type(tb).__name__}")
        W, H = int(image_size[0]), int(image_size[1])
        c = self.config
        out: list[Detection] = []
        n = len(truth)
        if n:
            u = rng.random(n)
            z = rng.standard_normal((n, 4))
            q = rng.random(n)  # confidence quantile
            for i, tb in enumerate(truth):
                if u[i] >= self.p_detect(tb):
                    continue
                w, h = tb.width, tb.height
                sx, sy, sw, sh = self.jitter_sigma(w, h)
                # Centre shift and size change; a jittered side never drops below min(size, 1 px).
                dx, dy = sx * z[i, 0], sy * z[i, 1]
                dw = max(sw * z[i, 2], min(w, 1.0) - w)
                dh = max(sh * z[i, 3], min(h, 1.0) - h)
                x0, y0, x1, y1 = tb.box
                box = _clip((x0 + dx - 0.5 * dw, y0 + dy - 0.5 * dh, x1 + dx + 0.5 * dw, y1 + dy + 0.5 * dh),
                            W, H)
                if box is None:
                    continue
                conf = _beta_quantile_mean(self.mean_confidence(w, tb.visible_fraction), c.conf_concentration,
                                           q[i])
                out.append(Detection(box=box, confidence=conf, t=float(t), truth_id=tb.truth_id))
        out.extend(self._false_alarms(t, W, H, rng, clutter))
        out.sort(key=lambda d: -d.confidence)
        return out

    def _false_alarms(
        self, t: float, W: int, H: int, rng: np.random.Generator, clutter: ArrayLike | None
    ) -> list[Detection]:
        c = self.config
        if c.fa_rate <= 0.0:
            return []
        k = int(rng.poisson(c.fa_rate))
        if k == 0:
            return []
        w = c.fa_width_px * np.exp(c.fa_width_sigma * rng.standard_normal(k))
        w = np.clip(w, 2.0, 0.25 * W)
        aspect = c.fa_aspect * np.exp(c.fa_aspect_sigma * rng.standard_normal(k))
        h = np.clip(w / aspect, 2.0, 0.25 * H)
        if clutter is None:
            cx, cy = rng.random(k) * W, rng.random(k) * H
        else:
            cx, cy = _sample_map(clutter, k, W, H, rng)
        # Keep the whole box inside the image.
        cx = np.clip(cx, 0.5 * w, W - 0.5 * w)
        cy = np.clip(cy, 0.5 * h, H - 0.5 * h)
        conf = rng.beta(c.fa_conf_a, c.fa_conf_b, size=k)
        return [Detection(box=(float(cx[i] - 0.5 * w[i]), float(cy[i] - 0.5 * h[i]),
                               float(cx[i] + 0.5 * w[i]), float(cy[i] + 0.5 * h[i])),
                          confidence=float(conf[i]), t=float(t), truth_id=-1) for i in range(k)]


def _clip(box: tuple[float, float, float, float], W: int, H: int) -> Box | None:
    """Clip to the image; None when nothing remains (the box fell outside the image)."""
    x0, y0 = max(0.0, box[0]), max(0.0, box[1])
    x1, y1 = min(float(W), box[2]), min(float(H), box[3])
    if x1 <= x0 or y1 <= y0:
        return None
    return (float(x0), float(y0), float(x1), float(y1))


def _beta_quantile_mean(mean: float, concentration: float, q: float) -> float:
    """The ``q`` quantile of Beta(mean * kappa, (1 - mean) * kappa); degenerate means returned as is."""
    if mean >= 1.0 - 1e-9 or mean <= 1e-9:
        return float(min(max(mean, 0.0), 1.0))
    return float(betaincinv(mean * concentration, (1.0 - mean) * concentration, q))


def _sample_map(
    clutter: ArrayLike, k: int, W: int, H: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """k points (x, y) in image pixels, with density proportional to the weight map."""
    m = np.asarray(clutter, dtype=np.float64)
    if m.ndim != 2 or m.size == 0:
        raise ValueError(f"clutter: shape {m.shape} not allowed; expected a 2-D weight map")
    if not np.all(np.isfinite(m)) or np.any(m < 0):
        raise ValueError("clutter: weights must be finite and >= 0")
    total = m.sum()
    if total <= 0.0:
        return rng.random(k) * W, rng.random(k) * H
    mh, mw = m.shape
    cell = rng.choice(m.size, size=k, p=(m / total).ravel())
    ci, cj = np.divmod(cell, mw)
    x = (cj + rng.random(k)) * (W / mw)
    y = (ci + rng.random(k)) * (H / mh)
    return x, y
