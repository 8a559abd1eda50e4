"""Distance regressors: the published CNN (baseline) and ours.

**Published** (SPEC §3): crop resized (bicubic) to 80 x 150, conv3x3(8)-BN-ReLU-avgpool2,
conv3x3(16)-BN-ReLU-avgpool2, conv3x3(32)-BN-ReLU-avgpool2, conv3x3(32)-BN-ReLU, dropout 0.2,
fully connected -> 1 scalar (metres); optionally the box width and height in pixels beside
the crop (which helped most in the paper).

**Ours**: a square crop with context around the box plus the box geometry *normalised by
the focal length* -- log(fx / w), log(fx / h), h / w, and the box centre's offset from the
principal point / fx -- so one model serves cameras of any FOV and resolution. It regresses
log-distance relative to the pinhole prior ``log(fx / w)`` (the network learns the drone's
apparent size from its look, and the corrections for yaw, roll and truncation) and a
log-variance, trained with the Gaussian negative log-likelihood (or Huber on the mean), so
its sigma is a calibrated measurement noise for the tracker. ``beta_nll`` (Seitzer et al., "On
the pitfalls of heteroscedastic uncertainty estimation", ICLR 2022; the default) weights each
sample's NLL by its detached variance**beta, normalised over the batch: plain NLL divides the
mean's gradient by the variance, so the hard samples (small, foggy, truncated boxes) that
dominate the RMSE are the ones it fits least. ``border`` adds how far the box lies from the
image edges (in box sizes): a box cut by the border no longer measures the drone. By default
the last feature map is flattened, not averaged: *where* the rotors and arms lie inside the
box tells the yaw, hence which span of the airframe the box width measures (20.7 % -> 15.3 %
relative RMSE at >= 12 px in the comparison of README "Learned perception").
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import torch
from torch import nn

from perception.distance.sigma_scale import SigmaScale
from perception.types import DRONE_TYPES
from perception.validation import Config, option

PUBLISHED_INPUT = (80, 150)  # rows x cols
N_GEOMETRY = 7
"""Box-geometry features: the five focal-normalised ones, then the two border gaps (``border``)."""
N_GEOMETRY_NO_BORDER = 5
PIXEL_SCALE_COLUMN = 7
"""Column of :func:`geometry_features` that holds log(the crop's pixels per radian / 1000) (``pixel_scale``)."""
PIXEL_SCALE_REFERENCE = 1000.0
GEOMETRY_COLUMNS = 8
"""Width of the :func:`geometry_features` tensor; a net reads the columns its config asks for."""


class PublishedDistanceCNN(nn.Module):
    """The published architecture, exactly; ``with_box_size`` appends (w, h) px before the FC."""

    def __init__(self, with_box_size: bool = True):
        super().__init__()
        self.with_box_size = with_box_size

        def block(cin: int, cout: int, pool: bool) -> list[nn.Module]:
            layers: list[nn.Module] = [nn.Conv2d(cin, cout, 3, padding=1), nn.BatchNorm2d(cout), nn.ReLU()]
            return layers + ([nn.AvgPool2d(2)] if pool else [])

        self.features = nn.Sequential(*block(3, 8, True), *block(8, 16, True), *block(16, 32, True),
                                      *block(32, 32, False), nn.Dropout(0.2), nn.Flatten())
        rows, cols = PUBLISHED_INPUT
        n = 32 * (rows // 8) * (cols // 8)
        self.fc = nn.Linear(n + (2 if with_box_size else 0), 1)

    def forward(self, x: torch.Tensor, box_wh: torch.Tensor | None = None) -> torch.Tensor:
        """Distance (m), shape (N,), from crops (N, 3, 80, 150) in [0, 1] and box sizes (N, 2) px."""
        f = self.features(x - 0.5)
        if self.with_box_size:
            if box_wh is None:
                raise ValueError("box_wh: required by a PublishedDistanceCNN built with_box_size=True")
            f = torch.cat([f, box_wh / 100.0], dim=1)
        return self.fc(f).squeeze(1)


@dataclass(frozen=True)
class DistanceConfig(Config):
    """Architecture of our distance regressor (stored in its checkpoint)."""

    input_size: int = option(48, ge=16, le=256, doc="square crop side (px)")
    context: float = option(1.6, ge=1.0, le=4.0, doc="crop side = context x the box's longer side")
    width: int = option(32, ge=8, le=256, doc="channels of the last conv block")
    loss: str = option("beta_nll", choices=("nll", "beta_nll", "huber", "mse"),
                       doc="nll learns a calibrated sigma too; beta_nll weights it by the detached variance**beta")
    beta: float = option(0.5, ge=0.0, le=1.0, doc="exponent of beta_nll (0: plain nll, 1: the mean fitted as by mse)")
    border: bool = option(True, doc="also feed the box's gaps to the image edges (a cut box does not measure "
                                    "the drone)")
    blocks: int = option(3, ge=2, le=5, doc="conv blocks (each halves the map)")
    spatial: bool = option(True, doc="keep the last feature map's layout (flatten) instead of global average "
                                      "pooling: where the drone's parts lie in the box tells its yaw")
    type_weight: float = option(0.0, ge=0.0, le=10.0, doc="weight of an auxiliary drone-type classification loss "
                                                         "(0: no type head); the type sets the physical size")
    aim_weight: float = option(0.0, ge=0.0, le=100.0, doc="weight of the aim-point loss (0: no aim head): the net "
                               "also predicts where the target's centre of mass images, as an offset from the box "
                               "centre in box widths and heights (a hanging payload stretches the box downwards)")
    pixel_scale: bool = option(False, doc="also feed log(the crop's pixels per radian / 1000): trained with "
                               "rescale augmentation, the net learns what the blur of a lower-resolution camera "
                               "means instead of reading it as distance")


def geometry_features(box: torch.Tensor, fx: torch.Tensor, cx: torch.Tensor, cy: torch.Tensor,
                      crop_fx: torch.Tensor | None = None, width: torch.Tensor | None = None,
                      height: torch.Tensor | None = None) -> torch.Tensor:
    """(N, 8) box geometry from boxes (N, 4) px and intrinsics (N,): log(fx/w), log(fx/h), h/w, the
    centre's offset from the principal point / fx (u, v), the gap to the nearer image edge in box
    widths (left/right) and heights (top/bottom), capped at 1 (0: the box touches the border), and
    log(crop_fx / 1000): the pixels per radian of the crop the net sees (default ``fx``; fewer when
    the crop was resampled). ``width`` / ``height``: the image's size in pixels (default 2 cx by 2 cy)."""
    w = (box[:, 2] - box[:, 0]).clamp(min=0.5)
    h = (box[:, 3] - box[:, 1]).clamp(min=0.5)
    u = 0.5 * (box[:, 0] + box[:, 2])
    v = 0.5 * (box[:, 1] + box[:, 3])
    right = 2 * cx if width is None else width
    bottom = 2 * cy if height is None else height
    gap_u = (torch.minimum(box[:, 0], right - box[:, 2]) / w).clamp(0.0, 1.0)
    gap_v = (torch.minimum(box[:, 1], bottom - box[:, 3]) / h).clamp(0.0, 1.0)
    density = torch.log((fx if crop_fx is None else crop_fx) / PIXEL_SCALE_REFERENCE)
    return torch.stack([torch.log(fx / w), torch.log(fx / h), h / w, (u - cx) / fx, (v - cy) / fx, gap_u, gap_v,
                        density], dim=1)


class DistanceOutputs(NamedTuple):
    """Everything :class:`DistanceNet` predicts for a batch of N crops."""

    mu: torch.Tensor  # (N,) log-distance mean
    log_var: torch.Tensor  # (N,) log-variance of the log-distance
    types: torch.Tensor | None  # (N, 5) drone-type logits, None without a type head
    aim: torch.Tensor | None  # (N, 2) centre-of-mass offset (du / w, dv / h) from the box centre, None without


def check_canonical_fx(value: object) -> float | None:
    """``canonical_fx`` as stored in a checkpoint: None, or a focal length in pixels (10 to 100,000)."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 10.0 <= float(value) <= 1e5:
        raise ValueError(f"canonical_fx: {value!r} is not allowed; a focal length in pixels from 10 to 100000, "
                         "or None (crops are used as they come)")
    return float(value)


class DistanceNet(nn.Module):
    """Our regressor: crop + focal-normalised geometry -> (distance m, sigma m). ``sigma_scale``
    multiplies the predicted sigma of log-range, by one number or per box-width bin (a
    :class:`SigmaScale` fitted on held-out data, :mod:`perception.distance.calibration`; 1: as trained).
    ``canonical_fx``: the focal length (px) of the camera it was trained on; a crop from a camera
    with a longer one is resampled to that many pixels per radian before the net sees it
    (:func:`perception.inputs.ranging_patch`); None: crops are used as they come."""

    def __init__(self, cfg: DistanceConfig, sigma_scale: float | SigmaScale = 1.0,
                 canonical_fx: float | None = None):
        super().__init__()
        self.cfg = cfg
        self.sigma_scale = SigmaScale.parse(sigma_scale)
        self.canonical_fx = check_canonical_fx(canonical_fx)
        c = cfg.width

        def block(cin: int, cout: int) -> list[nn.Module]:
            return [nn.Conv2d(cin, cout, 3, padding=1, bias=False), nn.BatchNorm2d(cout), nn.ReLU(), nn.MaxPool2d(2)]

        chans = [3] + [max(c >> (cfg.blocks - 1 - k), 4) for k in range(cfg.blocks)]
        layers = [m for k in range(cfg.blocks) for m in block(chans[k], chans[k + 1])]
        side = cfg.input_size >> cfg.blocks
        pool: list[nn.Module] = [nn.Flatten()] if cfg.spatial else [nn.AdaptiveAvgPool2d(1), nn.Flatten()]
        self.features = nn.Sequential(*layers, nn.Conv2d(c, c, 3, padding=1), nn.ReLU(), *pool)
        n_feat = c * side * side if cfg.spatial else c
        n_geometry = N_GEOMETRY if cfg.border else N_GEOMETRY_NO_BORDER
        columns = list(range(n_geometry)) + ([PIXEL_SCALE_COLUMN] if cfg.pixel_scale else [])
        self.register_buffer("geometry_columns", torch.tensor(columns), persistent=False)
        self.geometry = nn.Sequential(nn.Linear(len(columns), 32), nn.ReLU())
        hidden = 128 if cfg.spatial else 64
        self.n_types = len(DRONE_TYPES) if cfg.type_weight > 0 else 0
        n_out = 2 + self.n_types + (2 if cfg.aim_weight > 0 else 0)
        self.head = nn.Sequential(nn.Linear(n_feat + 32, hidden), nn.ReLU(), nn.Linear(hidden, n_out))

    def forward(self, x: torch.Tensor, geom: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(log-distance mean, log-variance of log-distance), each (N,)."""
        out = self.forward_all(x, geom)
        return out.mu, out.log_var

    def forward_all(self, x: torch.Tensor, geom: torch.Tensor) -> DistanceOutputs:
        """All heads: log-distance mean and log-variance, type logits and aim offset (when built)."""
        out = self.head(torch.cat([self.features(x - 0.5), self.geometry(geom[:, self.geometry_columns])], dim=1))
        prior = geom[:, 0] + math.log(0.5)  # pinhole prior for a 0.5 m wide drone: log(0.5 fx / w)
        k = 2 + self.n_types
        types = out[:, 2:k] if self.n_types else None
        aim = out[:, k:k + 2] if out.shape[1] > k else None
        log_var = out[:, 1] + 2.0 * self.sigma_scale.log_scale(geom[:, 0])
        return DistanceOutputs(prior + out[:, 0], log_var.clamp(-12.0, 4.0), types, aim)

    @staticmethod
    def add_pixel_scale_input(state: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """The weights of a net built without ``pixel_scale`` for one built with it (fine-tuning):
        the new input's weights are zero, so the net starts out computing exactly what it did."""
        w = state["geometry.0.weight"]
        return {**state, "geometry.0.weight": torch.cat([w, torch.zeros(w.shape[0], 1, dtype=w.dtype)], dim=1)}

    @property
    def has_aim(self) -> bool:
        """Whether this net predicts the aim point (centre-of-mass offset from the box centre)."""
        return self.cfg.aim_weight > 0

    @staticmethod
    def to_metres(mu: torch.Tensor, log_var: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Distance (median of the log-normal) and its 1-sigma in metres."""
        d = torch.exp(mu)
        return d, d * torch.sqrt(torch.expm1(log_var.exp()).clamp(min=0.0))
