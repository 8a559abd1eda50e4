"""The calibration a distance regressor applies to its sigma: a multiplier of the sigma of log-range,
one number or one per bin of the box's angular width (box width / fx).

Why by width: one scale fitted over all widths left the shipped ensemble's sigma too wide for
near, large boxes and too narrow for far, small ones (on held-out data the scale that calibrates
each bin runs from about 0.92 below 9 px to 0.65-0.75 above 30 px at fx = 1104 px). The bins
are taken on the angular width, which the network already sees (its first geometry feature
is ``log(fx / w)``), so a calibrated network needs no new input and its frozen graph applies
the steps itself. Fitting lives in :mod:`perception.distance.calibration`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch


def check_scale(value: Any, field: str = "sigma_scale") -> float:
    """``value`` as a float if it is an allowed sigma scale (0.1 to 10), else ValueError naming ``field``."""
    if isinstance(value, bool) or not isinstance(value, int | float) or not 0.1 <= float(value) <= 10.0:
        raise ValueError(f"{field}: {value!r} is not allowed; a sigma scale is a number from 0.1 to 10 "
                         "(1: the sigma as trained)")
    return float(value)


@dataclass(frozen=True)
class SigmaScale:
    """``scales[k]`` multiplies the sigma of log-range where the box's angular width ``w / fx``
    lies in bin ``k``: bin 0 up to ``edges[0]``, bin k above ``edges[k - 1]`` and up to
    ``edges[k]`` (``edges`` increasing, one fewer than ``scales``; none: one scale for all)."""

    scales: tuple[float, ...] = (1.0,)
    edges: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        scales = tuple(check_scale(s, f"sigma_scale.scales[{k}]") for k, s in enumerate(self.scales))
        edges = tuple(float(e) for e in self.edges)
        if len(scales) != len(edges) + 1:
            raise ValueError(f"sigma_scale: {len(scales)} scales and {len(edges)} edges given; a width-binned "
                             "scale has one edge fewer than scales")
        increasing = all(b > a for a, b in zip(edges, edges[1:], strict=False))
        if not increasing or any(not (math.isfinite(e) and e > 0) for e in edges):
            raise ValueError(f"sigma_scale.edges: {list(edges)} is not allowed; the edges are angular box widths "
                             "(w / fx), positive and strictly increasing")
        object.__setattr__(self, "scales", scales)
        object.__setattr__(self, "edges", edges)

    @classmethod
    def parse(cls, value: Any) -> SigmaScale:
        """From a checkpoint's ``config["sigma_scale"]``: a number, ``{"scales": [...], "edges": [...]}``
        or a :class:`SigmaScale`."""
        if isinstance(value, SigmaScale):
            return value
        if isinstance(value, dict):
            unknown = set(value) - {"scales", "edges"}
            if unknown or "scales" not in value:
                raise ValueError(f"sigma_scale: {value!r} is not allowed; a width-binned scale is "
                                 "{'scales': [...], 'edges': [...]}")
            return cls(tuple(value["scales"]), tuple(value.get("edges", ())))
        return cls((check_scale(value),))

    def to_config(self) -> float | dict[str, list[float]]:
        """What a checkpoint stores: the number for one scale, else the scales and edges."""
        return self.scales[0] if not self.edges else {"scales": list(self.scales), "edges": list(self.edges)}

    @property
    def is_identity(self) -> bool:
        """Whether the sigma is left as trained."""
        return all(s == 1.0 for s in self.scales)

    def bin_of(self, angular_width: np.ndarray) -> np.ndarray:
        """The bin index of each angular width (w / fx)."""
        return np.searchsorted(np.asarray(self.edges, float), np.asarray(angular_width, float), side="left")

    def for_widths(self, angular_width: np.ndarray) -> np.ndarray:
        """The scale applied at each angular width (w / fx)."""
        return np.asarray(self.scales, float)[self.bin_of(angular_width)]

    def log_scale(self, log_fx_over_w: torch.Tensor) -> torch.Tensor:
        """``log(scale)`` per sample from the network's geometry feature ``log(fx / w)``; a sum of
        steps, so a traced graph holds it without branches."""
        out = torch.full_like(log_fx_over_w, math.log(self.scales[0]))
        for edge, below, above in zip(self.edges, self.scales, self.scales[1:], strict=False):
            wider = log_fx_over_w < -math.log(edge)  # w / fx > edge, without an exp per sample
            out = out + (math.log(above) - math.log(below)) * wider.to(out.dtype)
        return out

    def describe(self, fx: float | None = None) -> str:
        """One line for a model card: the scale, or the scales with their edges (in px at ``fx``)."""
        if not self.edges:
            return f"{self.scales[0]:.3f}"
        unit = "px" if fx else "mrad"
        edges = " / ".join(f"{e * (fx if fx else 1000.0):.1f}" for e in self.edges)
        return (f"{' / '.join(f'{s:.3f}' for s in self.scales)} by box width, bins split at {edges} {unit}"
                + (f" (fx {fx:.0f} px)" if fx else " (w / fx)"))
