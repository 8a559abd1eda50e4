"""Spherical <-> Cartesian conversions and their Jacobians.

* Radar spherical (SPEC §4): the vector ``(rho, theta, phi)`` with ``theta`` the polar angle
  from the zenith and ``phi`` the azimuth from +x towards +y.
* Camera spherical: ``(range, azimuth, elevation)`` in the OpenCV camera frame, azimuth =
  atan2(x, z), elevation = atan2(-y, hypot(x, z)); ``range`` is the Euclidean distance.
* World directions: ENU azimuth (from east towards north) and elevation above the horizon.
"""

from __future__ import annotations

import math

import numpy as np

from perception.geometry.arrays import ArrayLike, check_shape


def spherical_to_cartesian(s: np.ndarray) -> np.ndarray:
    """(rho, theta, phi) (..., 3), theta from the zenith, to (x, y, z) = rho(sinθcosφ, sinθsinφ, cosθ)."""
    s = np.asarray(s, dtype=float)
    check_shape("s", s, (3,))
    rho, th, ph = s[..., 0], s[..., 1], s[..., 2]
    st = np.sin(th)
    return np.stack([rho * st * np.cos(ph), rho * st * np.sin(ph), rho * np.cos(th)], axis=-1)


def cartesian_to_spherical(p: np.ndarray) -> np.ndarray:
    """(x, y, z) (..., 3) to (rho, theta, phi), theta in [0, pi] from the zenith, phi in (-pi, pi]."""
    p = np.asarray(p, dtype=float)
    check_shape("p", p, (3,))
    x, y, z = p[..., 0], p[..., 1], p[..., 2]
    rho = np.sqrt(x * x + y * y + z * z)
    return np.stack([rho, np.arctan2(np.hypot(x, y), z), np.arctan2(y, x)], axis=-1)


def spherical_jacobian(s: np.ndarray) -> np.ndarray:
    """d(x, y, z)/d(rho, theta, phi) at ``s`` (3,), a 3x3 matrix."""
    rho, th, ph = (float(v) for v in s)
    st, ct, sp, cp = math.sin(th), math.cos(th), math.sin(ph), math.cos(ph)
    return np.array(
        [
            [st * cp, rho * ct * cp, -rho * st * sp],
            [st * sp, rho * ct * sp, rho * st * cp],
            [ct, -rho * st, 0.0],
        ]
    )


def camera_rae_to_xyz(rae: np.ndarray) -> np.ndarray:
    """Camera (range, azimuth, elevation) (..., 3) to camera-frame xyz (x right, y down, z forward)."""
    rae = np.asarray(rae, dtype=float)
    check_shape("rae", rae, (3,))
    d, az, el = rae[..., 0], rae[..., 1], rae[..., 2]
    ce = np.cos(el)
    return np.stack([d * ce * np.sin(az), -d * np.sin(el), d * ce * np.cos(az)], axis=-1)


def camera_xyz_to_rae(p: np.ndarray) -> np.ndarray:
    """Camera-frame xyz (..., 3) to (range, azimuth, elevation) per the conventions."""
    p = np.asarray(p, dtype=float)
    check_shape("p", p, (3,))
    x, y, z = p[..., 0], p[..., 1], p[..., 2]
    rng = np.sqrt(x * x + y * y + z * z)
    return np.stack([rng, np.arctan2(x, z), np.arctan2(-y, np.hypot(x, z))], axis=-1)


def camera_rae_jacobian(rae: np.ndarray) -> np.ndarray:
    """d(x, y, z)/d(range, azimuth, elevation) in the camera frame at ``rae`` (3,)."""
    d, az, el = (float(v) for v in rae)
    sa, ca, se, ce = math.sin(az), math.cos(az), math.sin(el), math.cos(el)
    return np.array(
        [[ce * sa, d * ce * ca, -d * se * sa], [-se, 0.0, -d * ce], [ce * ca, -d * ce * sa, -d * se * ca]]
    )


def direction_to_azel(v: np.ndarray) -> tuple[ArrayLike, ArrayLike]:
    """World (ENU) azimuth atan2(y, x) (from east towards north) and elevation above the horizon."""
    v = np.asarray(v, dtype=float)
    check_shape("v", v, (3,))
    az = np.arctan2(v[..., 1], v[..., 0])
    el = np.arctan2(v[..., 2], np.hypot(v[..., 0], v[..., 1]))
    if v.ndim == 1:
        return float(az), float(el)
    return az, el
