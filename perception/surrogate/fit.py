"""Fitting an :class:`~perception.surrogate.ErrorModel` from the learned models' outputs on labelled samples."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from scipy.optimize import minimize_scalar
from scipy.special import ndtri
from scipy.stats import rankdata

from perception.surrogate.model import QUANTILES, Correlation, ErrorModel, WidthBin

WIDTH_EDGES_PX = (0.0, 4.0, 8.0, 12.0, 20.0, 40.0, 80.0, math.inf)
"""Default bins of box width (px), those of the perception evaluation."""


def _normal_scores(values: np.ndarray, groups: np.ndarray) -> np.ndarray:
    """Each value's normal score ``Phi^-1((rank - 0.5) / n)`` within its group."""
    out = np.zeros(len(values))
    for g in np.unique(groups):
        m = groups == g
        out[m] = ndtri((rankdata(values[m]) - 0.5) / m.sum())
    return out


def lag_correlations(scores: np.ndarray, sequence: np.ndarray, frame: np.ndarray, max_lag: int
                     ) -> list[tuple[int, float, int]]:
    """(lag, Pearson correlation, pairs) of ``scores`` between frames ``lag`` apart in one sequence."""
    index = {(int(s), int(f)): i for i, (s, f) in enumerate(zip(sequence, frame, strict=True))}
    out = []
    for lag in range(1, max_lag + 1):
        pairs = [(i, index[(s, f + lag)]) for (s, f), i in index.items() if (s, f + lag) in index]
        if len(pairs) < 20:
            break
        a, b = (scores[[p[k] for p in pairs]] for k in (0, 1))
        if a.std() == 0 or b.std() == 0:  # constant scores (one value throughout): no correlation to measure
            continue
        out.append((lag, float(np.corrcoef(a, b)[0, 1]), len(pairs)))
    return out


def fit_correlation(corr: Sequence[tuple[int, float, int]]) -> Correlation:
    """The :class:`Correlation` whose ``persistent * rho**lag`` fits ``corr`` ((lag, r, pairs), weighted
    by pairs) best in least squares: for each ``rho`` the best ``persistent`` is closed-form."""
    if not corr:
        return Correlation()
    lags, r, n = (np.array([c[k] for c in corr], dtype=float) for k in range(3))
    r = np.clip(r, 0.0, 1.0)

    def persistent(rho: float) -> float:
        g = rho ** lags
        return float(np.clip(np.sum(n * g * r) / max(np.sum(n * g * g), 1e-12), 0.0, 1.0))

    def loss(rho: float) -> float:
        return float(np.sum(n * (persistent(rho) * rho ** lags - r) ** 2))

    rho = float(minimize_scalar(loss, bounds=(0.0, 0.9999), method="bounded").x)
    return Correlation(persistent(rho), rho)


def _width_masks(width: np.ndarray, lab: np.ndarray, edges: Sequence[float], min_samples: int) -> list[np.ndarray]:
    """Sample masks of the width bins; a bin with fewer than ``min_samples`` samples, or fewer than
    ``min_samples // 5`` of either class, is merged into a neighbour."""
    masks = [(width >= lo) & (width < hi) for lo, hi in zip(edges, edges[1:], strict=False)]
    masks = [m for m in masks if m.any()]
    per_class = max(1, min_samples // 5)

    def small(m: np.ndarray) -> bool:
        return m.sum() < min_samples or min((m & (lab == c)).sum() for c in (0, 1)) < per_class

    while len(masks) > 1 and any(small(m) for m in masks):
        k = next(i for i, m in enumerate(masks) if small(m))
        j = k - 1 if k > 0 else 1
        masks[min(j, k)] = masks[j] | masks[k]
        masks.pop(max(j, k))
    return masks


def _bins(masks: Sequence[np.ndarray], width: np.ndarray, err: np.ndarray, sigma_log: np.ndarray, prob: np.ndarray,
          lab: np.ndarray, aim: np.ndarray | None) -> tuple[WidthBin, ...]:
    q = np.asarray(QUANTILES)

    def quantiles(values: np.ndarray) -> tuple[float, ...]:
        return tuple(np.quantile(values, q).tolist())

    return tuple(WidthBin(float(np.median(width[m])), int(m.sum()), quantiles(err[m]), float(np.median(sigma_log[m])),
                          quantiles(prob[m & (lab == 1)]), quantiles(prob[m & (lab == 0)]),
                          quantiles(aim[m, 0]) if aim is not None else None,
                          quantiles(aim[m, 1]) if aim is not None else None) for m in masks)


def fit_error_model(true_range: np.ndarray, width_px: np.ndarray, pred_range: np.ndarray, pred_sigma: np.ndarray,
                    prob_loaded: np.ndarray, loaded: np.ndarray, sequence: np.ndarray, frame: np.ndarray, *,
                    aim_offset: np.ndarray | None = None, drone_type: Sequence[str] | None = None,
                    edges: Sequence[float] = WIDTH_EDGES_PX, min_samples: int = 50, max_lag: int = 31,
                    frame_interval_s: float = 1.0 / 30.0, meta: Mapping[str, Any] | None = None) -> ErrorModel:
    """An :class:`ErrorModel` from per-sample truth and model outputs (1-D arrays of equal length).

    ``sequence`` and ``frame`` say which samples are consecutive frames (``frame_interval_s`` apart)
    of one sequence, for the correlations. ``aim_offset`` (N, 2): the aim head's pixel minus where the
    target's centre truly images (None: no aim model). ``drone_type``: each sample's airframe, for
    per-type bins (a type with fewer than ``4 * min_samples`` samples keeps the pooled ones). Bins with
    fewer than ``min_samples`` samples, or fewer than ``min_samples // 5`` of either class, are merged
    with a neighbour.
    """
    arrays = [np.asarray(a, dtype=float).reshape(-1) for a in
              (true_range, width_px, pred_range, pred_sigma, prob_loaded, loaded, sequence, frame)]
    names = ("true_range", "width_px", "pred_range", "pred_sigma", "prob_loaded", "loaded", "sequence", "frame")
    n = len(arrays[0])
    for name, a in zip(names, arrays, strict=True):
        if len(a) != n or not np.all(np.isfinite(a)):
            raise ValueError(f"{name}: {len(a)} values is not allowed; expected {n} finite values like true_range")
    rng_true, width, rng_pred, sigma, prob, lab, seq, frm = arrays
    for name, a in (("true_range", rng_true), ("width_px", width), ("pred_range", rng_pred), ("pred_sigma", sigma)):
        if not np.all(a > 0):
            raise ValueError(f"{name}: {float(a.min())!r} is not allowed; every value must be > 0")
    if n < min_samples or not (set(np.unique(lab)) <= {0.0, 1.0}) or len(np.unique(lab)) < 2:
        raise ValueError(f"data: {n} samples with labels {sorted(set(np.unique(lab)))} is not allowed; expected at "
                         f"least {min_samples} samples, loaded labels 0 and 1 both present")
    aim = None
    if aim_offset is not None:
        aim = np.asarray(aim_offset, dtype=float)
        if aim.shape != (n, 2) or not np.all(np.isfinite(aim)):
            raise ValueError(f"aim_offset: shape {aim.shape} is not allowed; expected ({n}, 2) finite pixel offsets")
        aim = aim / width[:, None]
    types = None
    if drone_type is not None:
        types = np.asarray([str(t) for t in drone_type])
        if types.shape != (n,):
            raise ValueError(f"drone_type: {types.shape[0]} values is not allowed; expected {n}, one per sample")
    edge_list = [float(e) for e in edges]
    if (len(edge_list) < 2 or any(a >= c for a, c in zip(edge_list, edge_list[1:], strict=False))
            or not edge_list[0] <= width.min() or not width.max() < edge_list[-1]):
        raise ValueError(f"edges: {tuple(edges)} is not allowed; expected increasing bin edges from at most "
                         f"{width.min():g} to above {width.max():g} px (the samples' widths)")
    err = np.log(rng_pred / rng_true)
    sigma_log = sigma / rng_pred
    masks = _width_masks(width, lab, edges, min_samples)
    bins = _bins(masks, width, err, sigma_log, prob, lab, aim)
    group = np.zeros(n, dtype=int)
    for k, m in enumerate(masks):
        group[m] = k
    by_type: dict[str, tuple[WidthBin, ...]] = {}
    for t in sorted(set(types.tolist())) if types is not None else []:
        sel = types == t
        if sel.sum() < 4 * min_samples or len(np.unique(lab[sel])) < 2:
            continue
        idx = np.flatnonzero(sel)
        sub = _width_masks(width[sel], lab[sel], edges, min_samples)
        full = [np.isin(np.arange(n), idx[m]) for m in sub]
        by_type[t] = _bins(full, width, err, sigma_log, prob, lab, aim)
    corr = {"range": lag_correlations(_normal_scores(err, group), seq, frm, max_lag),
            "payload": lag_correlations(_normal_scores(prob, group * 2 + lab.astype(int)), seq, frm, max_lag)}
    if aim is not None:  # u and v pooled: one correlation for the aim point
        su, sv = _normal_scores(aim[:, 0], group), _normal_scores(aim[:, 1], group)
        cu, cv = lag_correlations(su, seq, frm, max_lag), lag_correlations(sv, seq, frm, max_lag)
        corr["aim"] = [(a[0], 0.5 * (a[1] + b[1]), a[2] + b[2]) for a, b in zip(cu, cv, strict=False)]
    info = dict(meta or {})
    info["lag_correlations"] = corr
    return ErrorModel(bins, fit_correlation(corr["range"]), fit_correlation(corr["payload"]),
                      float(frame_interval_s), info, fit_correlation(corr["aim"]) if aim is not None else None, by_type)
