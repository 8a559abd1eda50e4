"""Calibrating a distance regressor's sigma on held-out data: scales for the sigma of log-range.

A net trained with a (beta-)NLL loss learns its own sigma; an ensemble adds its members' spread
(:mod:`perception.distance.ensemble`), and where the members share their errors that spread
double-counts: the shipped two-member ensemble held 76-77 % of its errors within 1 sigma, not
68 %. The tracker takes sigma as the range measurement's noise, so a too-wide sigma makes it
trust the camera less than it should.

The fix keeps each prediction's relative confidence within a bin of box widths: multiply
every sigma of log-range by a scale ``s`` (:class:`~perception.distance.sigma_scale.SigmaScale`),
chosen on data no member was trained on so that the fraction of errors within 1 sigma (in
metres, as ``cuav evaluate perception`` counts ``within_1sigma``) equals the Gaussian 68.27 %,
in each of a few equal-count bins of the angular box width (:func:`fit_width_sigma_scale`) or
over all (:func:`fit_sigma_scale`). Matching that quantile, not the likelihood, keeps the few
gross errors (a drone ranged as another type) from inflating the scale.
"""

from __future__ import annotations

import math

import numpy as np

from perception.distance.sigma_scale import SigmaScale

ONE_SIGMA = math.erf(1.0 / math.sqrt(2.0))
"""Fraction of a Gaussian within one standard deviation of its mean (0.6827)."""
TWO_SIGMA = math.erf(2.0 / math.sqrt(2.0))


def log_variance(pred: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """The variance of log-range behind the metric (pred, sigma) of ``DistanceNet.to_metres``."""
    return np.log1p((np.asarray(sigma, float) / np.asarray(pred, float)) ** 2)


def scaled_sigma(pred: np.ndarray, sigma: np.ndarray, scale: float | np.ndarray) -> np.ndarray:
    """The metric sigma after multiplying the sigma of log-range by ``scale`` (one, or one per sample)."""
    pred = np.asarray(pred, float)
    return pred * np.sqrt(np.expm1(scale**2 * log_variance(pred, sigma)))


def coverage(true: np.ndarray, pred: np.ndarray, sigma: np.ndarray, k: float = 1.0) -> float:
    """Fraction of samples whose error is within ``k`` sigma (metres)."""
    return float(np.mean(np.abs(np.asarray(pred, float) - np.asarray(true, float)) <= k * np.asarray(sigma, float)))


def log_range_nll(true: np.ndarray, pred: np.ndarray, sigma: np.ndarray) -> float:
    """Mean Gaussian negative log-likelihood (nats) of the true log-range under the prediction's
    log-normal (median ``pred``, metric ``sigma``): a proper score of mean and sigma together,
    lower is better; unlike the coverage it charges a too-narrow sigma for its tail errors."""
    var = log_variance(pred, sigma)
    err = np.log(np.asarray(true, float) / np.asarray(pred, float))
    return float(np.mean(0.5 * np.log(2.0 * np.pi * var) + 0.5 * err**2 / var))


def fit_sigma_scale(true: np.ndarray, pred: np.ndarray, sigma: np.ndarray, target: float = ONE_SIGMA) -> float:
    """The scale ``s`` of the sigma of log-range for which a fraction ``target`` of the errors
    lies within 1 (scaled) sigma. Each sample is within 1 sigma for every ``s`` above
    ``sqrt(log1p((err / pred)**2) / var)``; ``s`` is the ``target`` quantile of those."""
    true, pred, sigma = (np.asarray(a, float).ravel() for a in (true, pred, sigma))
    if not (len(true) == len(pred) == len(sigma)) or len(true) < 20:
        raise ValueError(f"data: {len(true)} samples given ({len(pred)} predictions, {len(sigma)} sigmas); "
                         "fitting a sigma scale needs at least 20 samples with one prediction and sigma each")
    if not 0.0 < target < 1.0:
        raise ValueError(f"target: {target!r} is not allowed; a coverage is a fraction between 0 and 1")
    var = log_variance(pred, sigma)
    if np.any(~np.isfinite(var)) or np.any(var <= 0) or np.any(true <= 0):
        raise ValueError("data: the distances and sigmas must be finite and positive")
    needed = np.sqrt(np.log1p(((pred - true) / pred) ** 2) / var)
    return float(np.quantile(needed, target))


def fit_width_sigma_scale(true: np.ndarray, pred: np.ndarray, sigma: np.ndarray, angular_width: np.ndarray,
                          bins: int = 5, target: float = ONE_SIGMA) -> SigmaScale:
    """A :class:`SigmaScale` with one :func:`fit_sigma_scale` per bin of the angular box width
    (w / fx), the bins split near its quantiles so that each holds about as many samples (an
    edge lies midway between two widths of the data; ``bins=1``: one scale for all)."""
    true, pred, sigma, angular = (np.asarray(a, float).ravel() for a in (true, pred, sigma, angular_width))
    if isinstance(bins, bool) or not isinstance(bins, int) or not 1 <= bins <= 20:
        raise ValueError(f"bins: {bins!r} is not allowed; the number of width bins is an integer from 1 to 20")
    if len(angular) != len(true) or np.any(~np.isfinite(angular)) or np.any(angular <= 0):
        raise ValueError(f"angular_width: {len(angular)} values for {len(true)} samples; one finite, positive "
                         "box width / fx per sample is needed")
    if len(true) < 20 * bins:
        raise ValueError(f"bins: {bins} bins of {len(true)} samples leave fewer than 20 per bin; use fewer bins "
                         "or more data")
    # each edge midway between the data's widths on either side of the quantile: box widths are
    # often whole pixels, and an edge on a width would split its boxes by float rounding
    values = np.unique(angular)
    edges_at = []
    for q in np.quantile(angular, np.arange(1, bins) / bins):
        k = int(np.searchsorted(values, q, side="right"))
        edges_at.append(0.5 * (values[k - 1] + values[k]) if k < len(values) else float("nan"))
    edges = tuple(float(e) for e in edges_at)
    if not all(math.isfinite(e) for e in edges) or any(b <= a for a, b in zip(edges, edges[1:], strict=False)):
        raise ValueError(f"bins: {bins} equal-count bins need distinct box widths; these data repeat widths "
                         f"({len(values)} distinct values)")
    index = SigmaScale((1.0,) * bins, edges).bin_of(angular)
    return SigmaScale(tuple(fit_sigma_scale(true[index == k], pred[index == k], sigma[index == k], target)
                            for k in range(bins)), edges)


def coverage_curve(true: np.ndarray, pred: np.ndarray, sigma: np.ndarray,
                   ks: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(k, observed fraction within k sigma, the Gaussian's) for k from 0 to 3 sigma: a reliability
    curve for a regressor (observed above the Gaussian: sigma too wide; below: too narrow)."""
    ks = np.linspace(0.0, 3.0, 31) if ks is None else np.asarray(ks, float)
    observed = np.array([coverage(true, pred, sigma, float(k)) for k in ks])
    return ks, observed, _gaussian_coverage(ks)


def _gaussian_coverage(ks: np.ndarray) -> np.ndarray:
    return np.array([math.erf(k / math.sqrt(2.0)) for k in ks])


def plot_coverage(true: np.ndarray, pred: np.ndarray, sigma: np.ndarray, width: np.ndarray, path) -> None:
    """PNG of :func:`coverage_curve` over all samples and at >= / < 12 px box width."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    true, pred, sigma, width = (np.asarray(a, float) for a in (true, pred, sigma, width))
    fig, ax = plt.subplots(figsize=(6, 5), constrained_layout=True)
    ks = np.linspace(0.0, 3.0, 31)
    ax.plot(ks, _gaussian_coverage(ks), "k--", lw=1, label="Gaussian (ideal)")
    for name, m in (("all", np.ones_like(true, bool)), (">= 12 px", width >= 12), ("< 12 px", width < 12)):
        if m.any():
            _, observed, _ = coverage_curve(true[m], pred[m], sigma[m], ks)
            ax.plot(ks, observed, "-", label=f"{name} (n={int(m.sum())}; {observed[10]:.0%} within 1σ)")
    ax.set_xlabel("k (error within k predicted sigma)")
    ax.set_ylabel("fraction of samples")
    ax.set_title("distance sigma: observed against Gaussian coverage")
    ax.set_xlim(0, 3)
    ax.set_ylim(0, 1)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right")
    fig.savefig(path, dpi=110)
    plt.close(fig)
