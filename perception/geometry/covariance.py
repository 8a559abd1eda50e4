"""Covariance propagation of the spherical -> Cartesian conversions: by the analytic Jacobian and by
the unscented transform (filterpy's ``MerweScaledSigmaPoints``); covariances are in the order of
the spherical vector (radar ``(rho, theta, phi)``, camera ``(range, azimuth, elevation)``)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import scipy.linalg
from filterpy.kalman import MerweScaledSigmaPoints
from filterpy.kalman import unscented_transform as _filterpy_ut

from perception.geometry.spherical import (
    camera_rae_jacobian,
    camera_rae_to_xyz,
    spherical_jacobian,
    spherical_to_cartesian,
)


def _check_cov(name: str, cov: np.ndarray, n: int) -> np.ndarray:
    cov = np.asarray(cov, dtype=float)
    if cov.shape != (n, n) or not np.all(np.isfinite(cov)):
        raise ValueError(f"{name}: shape {cov.shape} is not allowed; expected a finite ({n}, {n}) covariance")
    return cov


def jacobian_covariance(jacobian: np.ndarray, cov: np.ndarray) -> np.ndarray:
    """First-order propagated covariance J Σ Jᵀ."""
    J = np.asarray(jacobian, dtype=float)
    return J @ _check_cov("cov", cov, J.shape[1]) @ J.T


def spherical_to_cartesian_cov(s: np.ndarray, cov: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(xyz, Σ_cart) from (rho, theta, phi) and its covariance by the Jacobian (SPEC §4)."""
    s = np.asarray(s, dtype=float)
    return spherical_to_cartesian(s), jacobian_covariance(spherical_jacobian(s), cov)


def camera_rae_to_xyz_cov(rae: np.ndarray, cov: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(xyz_c, Σ) from camera (range, azimuth, elevation) and its covariance by the Jacobian."""
    rae = np.asarray(rae, dtype=float)
    return camera_rae_to_xyz(rae), jacobian_covariance(camera_rae_jacobian(rae), cov)


def _robust_sqrt(P: np.ndarray) -> np.ndarray:
    """U with UᵀU = P: Cholesky, or a symmetric eigen square root for semi-definite P."""
    try:
        return scipy.linalg.cholesky(P)
    except np.linalg.LinAlgError:
        w, V = np.linalg.eigh(0.5 * (P + P.T))
        return (V * np.sqrt(np.clip(w, 0.0, None))) @ V.T


def unscented_transform(
    fn: Callable[[np.ndarray], np.ndarray],
    mean: np.ndarray,
    cov: np.ndarray,
    *,
    alpha: float = 1.0,
    beta: float = 2.0,
    kappa: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Mean and covariance of ``fn(x)`` for x ~ N(mean, cov) by the scaled unscented transform.

    ``fn`` maps sigma points (2n+1, n) to outputs (2n+1, m). Sigma points come from filterpy's
    ``MerweScaledSigmaPoints``; the defaults (alpha 1, beta 2, kappa 3 - n) are Julier's choice
    for Gaussian inputs (for n = 3 the sigma points sit at ±sqrt(3)σ). Outputs that are angles
    must not wrap across ±pi between sigma points (true for the conversions here).
    """
    mean = np.asarray(mean, dtype=float).ravel()
    n = mean.size
    cov = _check_cov("cov", cov, n)
    pts = MerweScaledSigmaPoints(
        n, alpha=alpha, beta=beta, kappa=(3.0 - n) if kappa is None else kappa, sqrt_method=_robust_sqrt
    )
    sig = pts.sigma_points(mean, cov)
    out = np.asarray(fn(sig), dtype=float)
    m, c = _filterpy_ut(out, pts.Wm, pts.Wc)
    return m, 0.5 * (c + c.T)


def spherical_to_cartesian_ut(
    s: np.ndarray, cov: np.ndarray, **kwargs: float
) -> tuple[np.ndarray, np.ndarray]:
    """(mean xyz, Σ_cart) from (rho, theta, phi) and its covariance by the unscented transform."""
    return unscented_transform(spherical_to_cartesian, s, cov, **kwargs)


def camera_rae_to_xyz_ut(rae: np.ndarray, cov: np.ndarray, **kwargs: float) -> tuple[np.ndarray, np.ndarray]:
    """(mean xyz_c, Σ) from camera (range, azimuth, elevation) and covariance by the unscented transform."""
    return unscented_transform(camera_rae_to_xyz, rae, cov, **kwargs)
