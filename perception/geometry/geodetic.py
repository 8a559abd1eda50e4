"""Geodetic <-> local ENU/NED through pymap3d around a :class:`GeodeticOrigin`, and the flat-earth
small-distance formula kept for comparison only."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pymap3d

from perception.geometry.arrays import ArrayLike, check_shape
from perception.geometry.rotations import wrap_angle
from perception.validation import Config, option

WGS84_A = 6378137.0
"""WGS-84 semi-major axis (m)."""
WGS84_E2 = 6.69437999014e-3
"""WGS-84 first eccentricity squared."""


@dataclass(frozen=True)
class GeodeticOrigin(Config):
    """The world frame's origin on the WGS-84 ellipsoid (default: PX4's SITL home, Zurich)."""

    lat_deg: float = option(47.397742, ge=-90.0, le=90.0, doc="latitude (deg)")
    lon_deg: float = option(8.545594, ge=-180.0, le=180.0, doc="longitude (deg)")
    alt_m: float = option(488.0, ge=-1000.0, le=100000.0, doc="ellipsoidal altitude (m)")


def _check_geodetic(lat_deg: ArrayLike, lon_deg: ArrayLike, alt_m: ArrayLike) -> None:
    """ValueError naming the field unless every latitude is in [-90, 90] deg and all values are finite
    (pymap3d would return millions of metres, or NaN, for them without a word)."""
    for name, value, limit in (("lat_deg", lat_deg, 90.0), ("lon_deg", lon_deg, None), ("alt_m", alt_m, None)):
        a = np.asarray(value, dtype=float)
        bad = ~np.isfinite(a) if limit is None else ~(np.abs(a) <= limit)
        if np.any(bad):
            first = float(a[bad].reshape(-1)[0])
            allowed = "finite numbers" if limit is None else f"numbers in [-{limit:g}, {limit:g}]"
            raise ValueError(f"{name}: {first!r} is not allowed; expected {allowed}")


def geodetic_to_enu(
    lat_deg: ArrayLike, lon_deg: ArrayLike, alt_m: ArrayLike, origin: GeodeticOrigin
) -> np.ndarray:
    """WGS-84 lat/lon (deg)/altitude (m) to local ENU (..., 3) around ``origin`` (pymap3d, exact)."""
    _check_geodetic(lat_deg, lon_deg, alt_m)
    e, n, u = pymap3d.geodetic2enu(lat_deg, lon_deg, alt_m, origin.lat_deg, origin.lon_deg, origin.alt_m)
    return np.stack(np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (e, n, u))), axis=-1)


def enu_to_geodetic(enu: np.ndarray, origin: GeodeticOrigin) -> tuple[ArrayLike, ArrayLike, ArrayLike]:
    """Local ENU (..., 3) around ``origin`` to (lat_deg, lon_deg, alt_m) (pymap3d, exact)."""
    enu = np.asarray(enu, dtype=float)
    check_shape("enu", enu, (3,))
    lat, lon, h = pymap3d.enu2geodetic(
        enu[..., 0], enu[..., 1], enu[..., 2], origin.lat_deg, origin.lon_deg, origin.alt_m
    )
    if enu.ndim == 1:
        return float(lat), float(lon), float(h)
    return np.asarray(lat), np.asarray(lon), np.asarray(h)


def enu_to_ned(enu: np.ndarray) -> np.ndarray:
    """ENU (..., 3) to NED (..., 3) (swap east/north, negate up)."""
    enu = np.asarray(enu, dtype=float)
    return np.stack([enu[..., 1], enu[..., 0], -enu[..., 2]], axis=-1)


ned_to_enu = enu_to_ned  # the map is its own inverse


def geodetic_to_ned(
    lat_deg: ArrayLike, lon_deg: ArrayLike, alt_m: ArrayLike, origin: GeodeticOrigin
) -> np.ndarray:
    """WGS-84 lat/lon/alt to local NED (..., 3) around ``origin``."""
    return enu_to_ned(geodetic_to_enu(lat_deg, lon_deg, alt_m, origin))


def ned_to_geodetic(ned: np.ndarray, origin: GeodeticOrigin) -> tuple[ArrayLike, ArrayLike, ArrayLike]:
    """Local NED (..., 3) around ``origin`` to (lat_deg, lon_deg, alt_m)."""
    return enu_to_geodetic(ned_to_enu(ned), origin)


def _flat_radii(origin: GeodeticOrigin, radius_m: float | None) -> tuple[float, float]:
    """(north metres per rad of latitude, east metres per rad of longitude) at the origin."""
    phi = math.radians(origin.lat_deg)
    if radius_m is None:
        s2 = math.sin(phi) ** 2
        rn = WGS84_A / math.sqrt(1.0 - WGS84_E2 * s2)  # prime vertical radius of curvature
        rm = rn * (1.0 - WGS84_E2) / (1.0 - WGS84_E2 * s2)  # meridian radius of curvature
        return rm + origin.alt_m, (rn + origin.alt_m) * math.cos(phi)
    if not radius_m > 0:
        raise ValueError(f"radius_m: {radius_m!r} is not allowed; expected > 0 or None")
    return radius_m, radius_m * math.cos(phi)


def flat_earth_geodetic_to_enu(
    lat_deg: ArrayLike,
    lon_deg: ArrayLike,
    alt_m: ArrayLike,
    origin: GeodeticOrigin,
    radius_m: float | None = None,
) -> np.ndarray:
    """Flat-earth small-distance approximation of :func:`geodetic_to_enu`, for comparison only.

    north = R_M·Δlat, east = R_N·cos(lat0)·Δlon, up = Δalt. With ``radius_m=None`` R_M and R_N
    are WGS-84's meridian and prime-vertical radii of curvature at the origin plus its altitude
    (MATLAB's ``lla2flat`` form); with a number, a spherical earth of that radius (the formula
    R·Δlat, R·cos(lat0)·Δlon used in the published work). It ignores the earth's curvature (the
    local-up error grows as d²/2R, ~8 cm at 1 km); use :func:`geodetic_to_enu` in the pipeline.
    """
    rm, re = _flat_radii(origin, radius_m)
    dlat = np.radians(np.asarray(lat_deg, dtype=float) - origin.lat_deg)
    dlon = wrap_angle(np.radians(np.asarray(lon_deg, dtype=float) - origin.lon_deg))
    return np.stack(
        np.broadcast_arrays(re * dlon, rm * dlat, np.asarray(alt_m, dtype=float) - origin.alt_m), axis=-1
    )


def flat_earth_enu_to_geodetic(
    enu: np.ndarray, origin: GeodeticOrigin, radius_m: float | None = None
) -> tuple[ArrayLike, ArrayLike, ArrayLike]:
    """Inverse of :func:`flat_earth_geodetic_to_enu` (comparison only)."""
    enu = np.asarray(enu, dtype=float)
    check_shape("enu", enu, (3,))
    rm, re = _flat_radii(origin, radius_m)
    lat = origin.lat_deg + np.degrees(enu[..., 1] / rm)
    lon = origin.lon_deg + np.degrees(enu[..., 0] / re)
    alt = origin.alt_m + enu[..., 2]
    if enu.ndim == 1:
        return float(lat), float(lon), float(alt)
    return lat, lon, alt
