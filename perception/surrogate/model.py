"""The error model and the correlated draws from it (see :mod:`perception.surrogate`)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.special import ndtr

from perception.validation import check_number

QUANTILES = tuple(float(q) for q in np.linspace(0.0, 1.0, 41))
"""Levels at which each error distribution is stored (every 2.5 %)."""


@dataclass(frozen=True)
class WidthBin:
    """The learned models' errors on boxes of one width bin (``width_px``: the median width of its samples)."""

    width_px: float
    n: int
    log_ratio: tuple[float, ...]  # quantiles (QUANTILES) of ln(range_pred / range_true)
    sigma_log: float  # median reported sigma of log-range
    prob_loaded: tuple[float, ...]  # quantiles of P(loaded) on loaded targets
    prob_unloaded: tuple[float, ...]  # quantiles of P(loaded) on unloaded targets
    aim_u: tuple[float, ...] | None = None  # quantiles of (aim u - true centre u) / box width
    aim_v: tuple[float, ...] | None = None  # quantiles of (aim v - true centre v) / box width


@dataclass(frozen=True)
class Correlation:
    """Correlation ``persistent * rho**lag`` of the normal scores ``lag`` frame intervals apart."""

    persistent: float = 0.0  # share of the variance that persists (0..1)
    rho: float = 0.0  # correlation of the persistent part per frame interval (0..1)

    def __post_init__(self) -> None:
        check_number("persistent", self.persistent, ge=0.0, le=1.0)
        check_number("rho", self.rho, ge=0.0, lt=1.0)

    def at(self, lag: float) -> float:
        return self.persistent * self.rho ** lag if lag > 0 else 1.0

    def time_constant_s(self, interval_s: float) -> float:
        """The persistent part's correlation time (s) with one lag = ``interval_s``: ρ^(dt/interval) = e^(−dt/τ)."""
        check_number("interval_s", interval_s, gt=0.0)
        return -interval_s / math.log(self.rho) if self.rho > 0.0 else 0.0  # rho < 1 is checked at construction


def _read(q: Sequence[float], u: float) -> float:
    return float(np.interp(u, QUANTILES, q))


@dataclass(frozen=True)
class ErrorModel:
    """Per-width error distributions and correlations over frames (see :mod:`perception.surrogate`)."""

    bins: tuple[WidthBin, ...]
    range_correlation: Correlation
    payload_correlation: Correlation
    frame_interval_s: float = 1.0 / 30.0
    meta: Mapping[str, Any] = field(default_factory=dict)  # where it came from: data, weights, command, figures
    aim_correlation: Correlation | None = None  # None: no aim model (angles at the box centre)
    by_type: Mapping[str, tuple[WidthBin, ...]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        check_number("frame_interval_s", self.frame_interval_s, gt=0.0, le=1.0)
        for name, bins in (("bins", self.bins), *((f"by_type.{k}", v) for k, v in self.by_type.items())):
            widths = [b.width_px for b in bins]
            rising = all(a < c for a, c in zip(widths, widths[1:], strict=False))
            if not widths or any(not w > 0 for w in widths) or not rising:
                raise ValueError(f"{name}: widths {widths} is not allowed; expected at least one bin, widths > 0 "
                                 "and increasing")

    @property
    def has_aim(self) -> bool:
        return self.aim_correlation is not None and all(b.aim_u is not None and b.aim_v is not None
                                                        for b in self.bins)

    def for_type(self, drone_type: str | None) -> ErrorModel:
        """The model with ``drone_type``'s own bins where it has them (else the pooled ones)."""
        bins = self.by_type.get(drone_type) if drone_type is not None else None
        return self if bins is None else dataclasses.replace(self, bins=bins, by_type={})

    def _mix(self, width_px: float) -> tuple[int, int, float]:
        check_number("width_px", width_px, gt=0.0)
        w = [b.width_px for b in self.bins]
        if width_px <= w[0]:
            return 0, 0, 0.0
        if width_px >= w[-1]:
            return len(w) - 1, len(w) - 1, 0.0
        k = int(np.searchsorted(w, width_px)) - 1
        a = (math.log(width_px) - math.log(w[k])) / (math.log(w[k + 1]) - math.log(w[k]))
        return k, k + 1, a

    def _quantile(self, name: str, width_px: float, u: float) -> float:
        i, j, a = self._mix(width_px)
        return (1 - a) * _read(getattr(self.bins[i], name), u) + a * _read(getattr(self.bins[j], name), u)

    def log_ratio(self, width_px: float, u: float) -> float:
        """The ``u``-quantile of ln(range_pred / range_true) at box width ``width_px``."""
        return self._quantile("log_ratio", width_px, u)

    def sigma_log(self, width_px: float) -> float:
        """The sigma of log-range the regressor typically reports at ``width_px``."""
        i, j, a = self._mix(width_px)
        return (1 - a) * self.bins[i].sigma_log + a * self.bins[j].sigma_log

    def prob_loaded(self, width_px: float, loaded: bool, u: float) -> float:
        """The ``u``-quantile of the classifier's P(loaded) at ``width_px`` for a (un)loaded target."""
        p = self._quantile("prob_loaded" if loaded else "prob_unloaded", width_px, u)
        return min(1.0, max(0.0, p))

    def aim_offset(self, width_px: float, u_u: float, u_v: float) -> tuple[float, float]:
        """The aim head's offset (pixels) from the true centre at ``width_px``, at quantiles ``u_u``, ``u_v``."""
        if not self.has_aim:
            raise ValueError("aim_offset: this error model has no aim model (fitted without aim offsets)")
        return (self._quantile("aim_u", width_px, u_u) * width_px, self._quantile("aim_v", width_px, u_v) * width_px)

    # ---- files: JSON, loading one never executes code (perception/surrogate/files.py) -------
    def to_dict(self) -> dict[str, Any]:
        from perception.surrogate.files import model_to_dict

        return model_to_dict(self)

    @classmethod
    def from_dict(cls, data: Any, source: str = "error model") -> ErrorModel:
        """An :class:`ErrorModel` from :meth:`to_dict`'s form; ValueError naming the bad field otherwise."""
        from perception.surrogate.files import model_from_dict

        return model_from_dict(data, source)

    def save(self, path: str | Path) -> None:
        from perception.surrogate.files import save_model

        save_model(self, path)

    @classmethod
    def load(cls, path: str | Path) -> ErrorModel:
        """Read a file written by :meth:`save`; ValueError naming the file and the field on anything else."""
        from perception.surrogate.files import load_model

        return load_model(path)


class ErrorProcess:
    """A stream of normal scores with ``correlation`` (one lag = ``interval_s``), read as a uniform
    quantile ``u = Phi(z)``: ``z = sqrt(p) s + sqrt(1 - p) e`` with ``s`` an AR(1) process (a gap of
    ``dt`` correlates it by ``rho ** (dt / interval_s)``) and ``e`` white, ``p`` the persistent share."""

    def __init__(self, correlation: Correlation, interval_s: float):
        if not isinstance(correlation, Correlation):
            raise ValueError(f"correlation: {correlation!r} is not allowed; expected a Correlation")
        check_number("interval_s", interval_s, gt=0.0)
        self.correlation, self.interval_s = correlation, float(interval_s)
        self.reset()

    def reset(self) -> None:
        self._slow: float | None = None
        self._t = -math.inf
        self._u = 0.5

    def draw(self, t: float, rng: np.random.Generator) -> float:
        """The quantile at time ``t`` (a draw at the same ``t`` again returns the same one)."""
        if self._slow is not None and t == self._t:
            return self._u
        e_slow, e_white = (float(v) for v in rng.standard_normal(2))
        if self._slow is None or t < self._t:
            self._slow = e_slow
        else:
            r = self.correlation.rho ** ((t - self._t) / self.interval_s)
            self._slow = r * self._slow + math.sqrt(1.0 - r * r) * e_slow
        p = self.correlation.persistent
        self._t = t
        self._u = float(ndtr(math.sqrt(p) * self._slow + math.sqrt(1.0 - p) * e_white))
        return self._u
