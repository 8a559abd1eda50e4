"""Camera azimuth/elevation from a box centre: the exact pinhole form and the published approximation.

Camera angles follow docs/conventions.md: azimuth = atan2(x_c, z_c) (positive right of the
optical axis), elevation = atan2(-y_c, hypot(x_c, z_c)) (positive above it). For a pixel ray
(x, y, z) = ((u - cx)/fx, (v - cy)/fy, 1) that gives azimuth = atan((u - cx)/fx) exactly as in
SPEC §3, and elevation = atan(-(v - cy)/fy / hypot((u - cx)/fx, 1)). SPEC's separable form
atan((v - cy)/fy) is the tilt in the camera's y-z plane; it equals our elevation (up to the
sign: v grows downwards) on the image's vertical centre line and differs off it. We keep the
conventions' definition so that (range, azimuth, elevation) -> camera xyz -> world is exact.

The published linear approximation maps pixel offsets from the image centre linearly onto
the field of view: azimuth ≈ ((u - W/2)/W)·hfov, elevation ≈ -((v - H/2)/H)·vfov, with vfov
derived from hfov and the aspect ratio, vfov = 2·atan(tan(hfov/2)·H/W) (square pixels).
It is exact at the centre and at the middle of each edge, and off by up to a few degrees in
between for a wide lens (see :func:`approx_error_bound`).
"""

from __future__ import annotations

import math

import numpy as np

from perception.camera_model import Intrinsics
from perception.geometry import direction_to_azel
from perception.types import Detection

ArrayLike = np.ndarray | float


def _scalar_or_array(*xs: ArrayLike) -> bool:
    return all(isinstance(x, int | float) for x in xs)


def pixel_to_angles(u: ArrayLike, v: ArrayLike, intr: Intrinsics) -> tuple[ArrayLike, ArrayLike]:
    """Exact pinhole (azimuth, elevation) (rad) of the ray through pixel (u, v)."""
    if _scalar_or_array(u, v):
        x, y = (u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy
        return math.atan(x), math.atan2(-y, math.hypot(x, 1.0))
    x = (np.asarray(u, dtype=float) - intr.cx) / intr.fx
    y = (np.asarray(v, dtype=float) - intr.cy) / intr.fy
    return np.arctan(x), np.arctan2(-y, np.hypot(x, 1.0))


def angles_to_pixel(
    azimuth: ArrayLike, elevation: ArrayLike, intr: Intrinsics
) -> tuple[ArrayLike, ArrayLike]:
    """Inverse of :func:`pixel_to_angles`: the pixel (u, v) where direction (azimuth, elevation) images.

    Requires |azimuth| < pi/2 and |elevation| < pi/2 (a direction in front of the camera).
    """
    az, el = np.asarray(azimuth, dtype=float), np.asarray(elevation, dtype=float)
    if np.any(np.abs(az) >= math.pi / 2) or np.any(np.abs(el) >= math.pi / 2):
        raise ValueError(
            f"azimuth/elevation: ({azimuth!r}, {elevation!r}) is not allowed; expected |angle| < pi/2"
        )
    # direction (cos el sin az, -sin el, cos el cos az) divided by z
    x = np.tan(az)
    y = -np.tan(el) / np.cos(az)
    u, v = intr.cx + intr.fx * x, intr.cy + intr.fy * y
    if _scalar_or_array(azimuth, elevation):
        return float(u), float(v)
    return u, v


def approx_pixel_to_angles(u: ArrayLike, v: ArrayLike, intr: Intrinsics) -> tuple[ArrayLike, ArrayLike]:
    """Published linear approximation: azimuth ≈ ((u − W/2)/W)·hfov, elevation ≈ −((v − H/2)/H)·vfov.

    ``vfov`` is derived from hfov and the aspect ratio (:attr:`Intrinsics.vfov`); offsets are
    measured from the image centre (W/2, H/2), not the principal point.
    """
    az = (np.asarray(u, dtype=float) - intr.width / 2.0) / intr.width * intr.hfov
    el = -(np.asarray(v, dtype=float) - intr.height / 2.0) / intr.height * intr.vfov
    if _scalar_or_array(u, v):
        return float(az), float(el)
    return az, el


def approx_angles_to_pixel(
    azimuth: ArrayLike, elevation: ArrayLike, intr: Intrinsics
) -> tuple[ArrayLike, ArrayLike]:
    """Inverse of :func:`approx_pixel_to_angles`."""
    u = intr.width / 2.0 + np.asarray(azimuth, dtype=float) / intr.hfov * intr.width
    v = intr.height / 2.0 - np.asarray(elevation, dtype=float) / intr.vfov * intr.height
    if _scalar_or_array(azimuth, elevation):
        return float(u), float(v)
    return u, v


def approx_error_bound(intr: Intrinsics) -> float:
    """Largest |approx − exact| azimuth (rad) along the horizontal centre line of the image.

    On that line the error is a·s − atan(s·tan a) with a = hfov/2 and s ∈ [−1, 1]; its extreme is
    at s* = sqrt((tan a / a − 1)) / tan a.
    """
    a = intr.hfov / 2.0
    t = math.tan(a)
    s = math.sqrt(max(t / a - 1.0, 0.0)) / t
    return abs(math.atan(s * t) - a * s)


def detection_angles(det: Detection, intr: Intrinsics, exact: bool = True) -> tuple[float, float]:
    """(azimuth, elevation) of a detection's box centre, exact pinhole or the published approximation."""
    u, v = det.center
    fn = pixel_to_angles if exact else approx_pixel_to_angles
    return fn(float(u), float(v), intr)  # type: ignore[return-value]


def angles_to_camera_direction(azimuth: ArrayLike, elevation: ArrayLike) -> np.ndarray:
    """Unit camera-frame direction(s) (..., 3) for camera (azimuth, elevation)."""
    az, el = np.asarray(azimuth, dtype=float), np.asarray(elevation, dtype=float)
    ce = np.cos(el)
    return np.stack(np.broadcast_arrays(ce * np.sin(az), -np.sin(el), ce * np.cos(az)), axis=-1)


def camera_angles_to_world(
    azimuth: ArrayLike, elevation: ArrayLike, rotation_world_camera: np.ndarray
) -> tuple[ArrayLike, ArrayLike]:
    """World-frame (azimuth, elevation) of the camera-frame direction (azimuth, elevation).

    ``rotation_world_camera`` maps camera vectors to the world (``Pose.rotation`` of the camera
    pose, built from the *measured* attitude in the pipeline). World azimuth is atan2(north,
    east), from east towards north; world elevation is above the horizontal plane.
    """
    R = np.asarray(rotation_world_camera, dtype=float)
    if R.shape != (3, 3):
        raise ValueError(f"rotation_world_camera: shape {R.shape} is not allowed; expected (3, 3)")
    return direction_to_azel(angles_to_camera_direction(azimuth, elevation) @ R.T)
