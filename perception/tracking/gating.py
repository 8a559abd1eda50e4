"""Gating algebra of the track filters: the χ²(3) gate quantile, 3x3 inverses by cofactors and the
bearing check of a camera measurement (see :mod:`perception.tracking.kalman` for how they are used)."""

from __future__ import annotations

import functools
import math

import numpy as np
from scipy.stats import chi2

from perception.tracking.measurements import PositionMeasurement


@functools.lru_cache(maxsize=64)
def chi2_3(p: float) -> float:
    return float(chi2.ppf(p, df=3))


def inv3_det(S: np.ndarray) -> tuple[np.ndarray, float]:
    """(inverse, determinant) of a symmetric positive-definite 3x3 matrix by cofactors (faster than numpy's)."""
    (a, b, c), (_, d, e), (_, _, f) = S.tolist()
    A, B, C = d * f - e * e, c * e - b * f, b * e - c * d
    det = a * A + b * B + c * C
    D, E, G = a * f - c * c, b * c - a * e, a * d - b * b
    return np.array([[A, B, C], [B, D, E], [C, E, G]]) * (1.0 / det), det


def bearing_d2(m: PositionMeasurement, position: np.ndarray, P: np.ndarray, behind_sigmas: float) -> float:
    """Mahalanobis d² (2 dof) of ``position`` (covariance ``P``) off the line of sight from ``m.origin``
    through ``m.z``, across the line; infinite when it lies behind the sensor by more than
    ``behind_sigmas`` of its own σ along the line (a track whose range has collapsed onto the camera is
    not shut out for good). (Scalar algebra on the measurement's precomputed
    :attr:`~PositionMeasurement.line_of_sight`: it runs for every camera measurement and each model of
    the IMM, where numpy's small-array calls cost more than the sums.)"""
    los = m.line_of_sight
    if los is None:
        return 0.0
    ox, oy, oz, ux, uy, uz, ax, ay, az, bx, by, bz, rho2, raa, rab, rbb = los
    px, py, pz = position.tolist()
    qx, qy, qz = px - ox, py - oy, pz - oz
    (p00, p01, p02), (_, p11, p12), (_, _, p22) = P.tolist()
    along = qx * ux + qy * uy + qz * uz
    if along < 0.0:
        var_along = (ux * (p00 * ux + p01 * uy + p02 * uz) + uy * (p01 * ux + p11 * uy + p12 * uz)
                     + uz * (p02 * ux + p12 * uy + p22 * uz))
        if along * along > behind_sigmas * behind_sigmas * var_along:
            return math.inf
    scale = max(1.0, (qx * qx + qy * qy + qz * qz) / rho2)  # angle errors grow with range; never shrink R
    pa = (p00 * ax + p01 * ay + p02 * az, p01 * ax + p11 * ay + p12 * az, p02 * ax + p12 * ay + p22 * az)
    c00 = ax * pa[0] + ay * pa[1] + az * pa[2] + scale * raa
    c01 = bx * pa[0] + by * pa[1] + bz * pa[2] + scale * rab
    c11 = (bx * (p00 * bx + p01 * by + p02 * bz) + by * (p01 * bx + p11 * by + p12 * bz)
           + bz * (p02 * bx + p12 * by + p22 * bz)) + scale * rbb
    o0 = ax * qx + ay * qy + az * qz
    o1 = bx * qx + by * qy + bz * qz
    return (c11 * o0 * o0 - 2.0 * c01 * o0 * o1 + c00 * o1 * o1) / (c00 * c11 - c01 * c01)


def inv3(S: np.ndarray) -> np.ndarray:
    """Inverse of a symmetric positive-definite 3x3 matrix by cofactors (faster than np.linalg.inv)."""
    return inv3_det(S)[0]
