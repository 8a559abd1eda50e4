"""The observer's camera: pose from body + gimbal, pinhole projection, TinyRenderer images.

Intrinsics come from :class:`perception.camera_model.Intrinsics` (what real-data tools use
too), and the projection matrix handed to PyBullet is built from them, so a point projected
with ``fx, fy, cx, cy`` lands on the pixel the renderer draws it on. A region of interest is
rendered alone with an off-axis frustum (``computeProjectionMatrix(left, right, bottom,
top, near, far)``) of the *same* camera: its pixels are the crop of the full frame.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from contextlib import AbstractContextManager, nullcontext
from dataclasses import dataclass

import numpy as np
import pybullet as p

from cuav_env.camera_config import CameraConfig
from cuav_env.sensors.ground import GroundConfig, ground_albedo, shade_ground
from cuav_env.sensors.sky import SkyConfig, composite, sky_image
from cuav_env.sensors.weather import SensorConfig, WeatherConfig, apply_weather, range_image, roi_margin
from perception.camera_model import Intrinsics
from perception.geometry import R_FLU_FROM_OPTICAL, euler_to_matrix

Box = tuple[float, float, float, float]


class FrameClock:
    """A camera's frame times, k / fps: whether a frame is due at ``t``; taking it moves the clock on (a step
    that lands between two frame times takes the frame it passed)."""

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self._next = 0

    def due(self, t: float, fps: float) -> bool:
        if t >= self._next / fps - 1e-9:
            self._next = math.floor(t * fps + 1e-9) + 1
            return True
        return False


@dataclass(frozen=True, slots=True)
class CameraPose:
    """Camera position (world, m) and rotation (camera-to-world, columns = camera axes)."""

    position: np.ndarray
    rotation: np.ndarray


@dataclass(frozen=True, slots=True)
class Frame:
    """A rendered image: RGB uint8 (h, w, 3), segmentation ids (h, w) (-1 = sky), depth (m)."""

    rgb: np.ndarray
    seg: np.ndarray
    depth: np.ndarray
    roi: tuple[int, int, int, int]  # the full-resolution region this image covers


def _block_mean(img: np.ndarray, s: int) -> np.ndarray:
    """Mean over s x s blocks (float32): the same sums in the same order for an ROI and its
    crop of the full frame, so anti-aliasing keeps ROI renders exact."""
    h, w = img.shape[0] // s, img.shape[1] // s
    acc = np.zeros((h, w) + img.shape[2:], dtype=np.float32)
    for i in range(s):
        for j in range(s):
            acc += img[i::s, j::s]
    return acc * np.float32(1.0 / (s * s))


def _block_min(img: np.ndarray, s: int) -> np.ndarray:
    out = img[::s, ::s].copy()
    for i in range(s):
        for j in range(s):
            np.minimum(out, img[i::s, j::s], out=out)
    return out


@dataclass(frozen=True, slots=True)
class ExactBox:
    """A target's box from the segmentation mask of an ROI render (full-resolution pixels)."""

    box: Box  # (x0, y0, x1, y1) pixel edges of the visible target pixels
    visible_pixels: int
    occluders: tuple[int, ...]  # bodies drawn in front of the target inside its box


@dataclass(frozen=True)
class ImageEffects:
    """Weather and sensor effects applied to every image the camera renders."""

    weather: WeatherConfig | None = None
    sensor: SensorConfig | None = None
    seed: int = 0  # per episode
    frame_index: int = 0  # per frame: the same for the full frame and every ROI of a step
    blur_px: tuple[float, float] = (0.0, 0.0)  # image motion during the exposure (full-res px)


@dataclass(frozen=True)
class Lighting:
    """Directional light for TinyRenderer."""

    direction: tuple[float, float, float] = (0.4, 0.5, 1.0)
    color: tuple[float, float, float] = (1.0, 1.0, 1.0)
    ambient: float = 0.6
    diffuse: float = 0.45
    specular: float = 0.05
    shadows: bool = False


class Camera:
    """A camera mounted on a body. ``mount="gimbal"`` keeps it level in roll and pitch."""

    def __init__(self, client: int, config: CameraConfig, sky: SkyConfig | None = None,
                 lighting: Lighting | None = None):
        self.client = client
        self.config = config
        self.intrinsics = Intrinsics.from_hfov(config.width, config.height, config.hfov_deg)
        self.sky = sky if sky is not None else SkyConfig.preset("cloudy")
        self.lighting = lighting or Lighting()
        self.ground: tuple[int, GroundConfig] | None = None  # (body id, texture) of a flat ground at z = 0
        self.cull: Callable[..., AbstractContextManager] | None = None  # e.g. World.visible_for, around renders
        self._tilt = euler_to_matrix(0.0, -math.radians(config.tilt_deg), 0.0) @ R_FLU_FROM_OPTICAL
        self._offset = np.asarray(config.offset, dtype=float)

    # --- geometry ------------------------------------------------------------------------
    def pose(self, body_position: tuple, body_quaternion: tuple) -> CameraPose:
        """Where the camera is and how it is oriented, given the body's pose."""
        qx, qy, qz, qw = body_quaternion
        r00, r01, r02 = 1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qz * qw), 2 * (qx * qz + qy * qw)
        r10, r11, r12 = 2 * (qx * qy + qz * qw), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qx * qw)
        r20, r21, r22 = 2 * (qx * qz - qy * qw), 2 * (qy * qz + qx * qw), 1 - 2 * (qx * qx + qy * qy)
        ox, oy, oz = self.config.offset
        bx, by, bz = body_position
        position = np.array((bx + r00 * ox + r01 * oy + r02 * oz, by + r10 * ox + r11 * oy + r12 * oz,
                             bz + r20 * ox + r21 * oy + r22 * oz))
        if self.config.mount == "gimbal":  # level in roll and pitch, follows the heading
            n = math.hypot(r00, r10)
            c, s = (r00 / n, r10 / n) if n > 1e-9 else (1.0, 0.0)
            base = ((c, -s, 0.0), (s, c, 0.0), (0.0, 0.0, 1.0))
        else:
            base = ((r00, r01, r02), (r10, r11, r12), (r20, r21, r22))
        return CameraPose(position, np.dot(base, self._tilt))

    def to_camera(self, points_world: np.ndarray, pose: CameraPose) -> np.ndarray:
        """World points (N, 3) in the camera's optical frame (N, 3)."""
        return (np.asarray(points_world, dtype=float) - pose.position) @ pose.rotation

    def project(self, points_world: np.ndarray, pose: CameraPose) -> tuple[np.ndarray, np.ndarray]:
        """Pixel coordinates (N, 2) at full resolution and depth along the axis (N,)."""
        pc = self.to_camera(points_world, pose)
        z = pc[:, 2]
        zs = np.where(z > 1e-6, z, 1e-6)
        k = self.intrinsics
        uv = np.stack([k.cx + k.fx * pc[:, 0] / zs, k.cy + k.fy * pc[:, 1] / zs], axis=1)
        return uv, z

    def box_of(self, points_world: np.ndarray, pose: CameraPose) -> tuple[Box | None, bool]:
        """Box (x0, y0, x1, y1) around projected points, clipped to the image, and whether it
        was truncated; ``None`` when no point is in front of the camera or the box misses
        the image."""
        pc = self.to_camera(points_world, pose)
        return self.box_of_camera_points(pc)

    def box_of_camera_points(self, pc: np.ndarray) -> tuple[Box | None, bool]:
        """:meth:`box_of` for points already in the camera frame (N, 3)."""
        near = self.config.near
        k = self.intrinsics
        us, vs = [], []
        all_front = True
        for x, y, z in pc.tolist():  # a handful of points: plain floats beat small-array NumPy calls
            if z > near:
                us.append(x / z)
                vs.append(y / z)
            else:
                all_front = False
        if not us:
            return None, False
        x0, x1 = k.cx + k.fx * min(us), k.cx + k.fx * max(us)
        y0, y1 = k.cy + k.fy * min(vs), k.cy + k.fy * max(vs)
        cx0, cy0 = max(x0, 0.0), max(y0, 0.0)
        cx1, cy1 = min(x1, float(k.width)), min(y1, float(k.height))
        if cx1 <= cx0 or cy1 <= cy0:
            return None, False
        truncated = not all_front or cx0 != x0 or cy0 != y0 or cx1 != x1 or cy1 != y1
        return (cx0, cy0, cx1, cy1), truncated

    # --- rendering -----------------------------------------------------------------------
    def _view_matrix(self, pose: CameraPose) -> tuple:
        eye = pose.position
        forward, down = pose.rotation[:, 2], pose.rotation[:, 1]
        return p.computeViewMatrix(eye.tolist(), (eye + forward).tolist(), (-down).tolist(),
                                   physicsClientId=self.client)

    def render_roi(self, pose: CameraPose, roi: tuple[int, int, int, int], size: tuple[int, int] | None = None,
                   effects: ImageEffects | None = None) -> Frame:
        """Render the full-resolution region ``roi = (x0, y0, x1, y1)`` (pixel edges), at its
        native size unless ``size = (w, h)`` is given, with sky, ground and optional
        weather/sensor effects. At native size the result equals the crop of :meth:`render`
        pixel for pixel; JPEG and motion blur reach across pixels, so for them the region is
        rendered with the margin of ``weather.roi_margin`` and cropped (equal within a couple
        of levels at the borders, exact inside).

        Native-size renders are anti-aliased: drawn at ``config.supersample`` x the resolution
        and averaged over each pixel's sub-samples (a real sensor integrates over its pixel
        area; TinyRenderer samples one point), before weather and sensor effects.
        """
        x0, y0, x1, y1 = roi
        k = self.intrinsics
        if not (0 <= x0 < x1 <= k.width and 0 <= y0 < y1 <= k.height):
            raise ValueError(f"roi: {roi!r} is not allowed; need 0 <= x0 < x1 <= {k.width}, "
                             f"0 <= y0 < y1 <= {k.height}")
        wants_effects = effects is not None and (effects.weather is not None or effects.sensor is not None)
        m = roi_margin(effects.sensor, effects.blur_px) if wants_effects and size is None else 0
        big = (max(0, x0 - m), max(0, y0 - m), min(k.width, x1 + m), min(k.height, y1 + m)) if m else roi
        rgb, seg, depth, rng_m = self._render_clean(pose, big, size, with_range=wants_effects)
        if wants_effects:
            weather = effects.weather if effects.weather is not None else WeatherConfig.preset("clear")
            rgb = apply_weather(rgb, rng_m, big[0], big[1], k.width, k.height, effects.frame_index, weather,
                                effects.seed, x1=big[2], y1=big[3], sensor=effects.sensor, blur_px=effects.blur_px)
        if m:
            ox, oy = x0 - big[0], y0 - big[1]
            sl = (slice(oy, oy + y1 - y0), slice(ox, ox + x1 - x0))
            rgb, seg, depth = rgb[sl], seg[sl], depth[sl]
        return Frame(rgb, seg, depth, (x0, y0, x1, y1))

    def _render_clean(self, pose: CameraPose, roi: tuple[int, int, int, int], size: tuple[int, int] | None,
                      with_range: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
        """RGB with sky and ground, segmentation, z-depth and (optionally) range along each ray."""
        x0, y0, x1, y1 = roi
        k = self.intrinsics
        w, h = size if size is not None else (x1 - x0, y1 - y0)
        ss = self.config.supersample if size is None else 1
        rgba, seg, depth = self._raw(pose, roi, (w * ss, h * ss))
        intr = (k.fx, k.fy, k.cx, k.cy)
        sky = sky_image(self.sky, pose.rotation, intr, roi=roi, out_size=(w * ss, h * ss))
        rgb = composite(rgba, seg, sky)
        ground_range = None
        if self.ground is not None:
            ground_id, ground_cfg = self.ground
            mask = seg == ground_id
            if mask.any():
                albedo, t = ground_albedo(ground_cfg, pose.rotation, intr, float(pose.position[2]), roi,
                                          (w * ss, h * ss),
                                          camera_xy=(float(pose.position[0]), float(pose.position[1])))
                rgb = shade_ground(rgb, mask, albedo)
                ground_range = (mask, t)
        rng_m = None
        if with_range:
            rng_m = range_image(depth, intr, roi, seg)
            if ground_range is not None:  # exact range on the ground plane (the z-buffer is not)
                rng_m[ground_range[0]] = ground_range[1][ground_range[0]]
        if ss > 1:
            rgb = _block_mean(rgb.astype(np.float32), ss)
            rgb = np.clip(rgb + np.float32(0.5), 0, 255).astype(np.uint8)
            if rng_m is not None:
                rng_m = _block_min(rng_m, ss)
            seg, depth = seg[::ss, ::ss], _block_min(depth, ss)
        return rgb, seg, depth, rng_m

    def _raw(self, pose: CameraPose, roi: tuple[int, int, int, int], size: tuple[int, int]
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """TinyRenderer output for ``roi`` at ``size``: RGBA, segmentation ids, z-depth (m)."""
        x0, y0, x1, y1 = roi
        w, h = size
        k = self.intrinsics
        n, f = self.config.near, self.config.far
        proj = p.computeProjectionMatrix(
            left=(x0 - k.cx) * n / k.fx, right=(x1 - k.cx) * n / k.fx,
            bottom=(k.cy - y1) * n / k.fy, top=(k.cy - y0) * n / k.fy, nearVal=n, farVal=f,
            physicsClientId=self.client)
        light = self.lighting
        with self.cull(pose, roi, k, n, f) if self.cull is not None else nullcontext():  # hide off-frustum tiles
            _, _, rgba, zbuf, seg = p.getCameraImage(
                w, h, self._view_matrix(pose), proj, lightDirection=list(light.direction),
                lightColor=list(light.color), lightAmbientCoeff=light.ambient, lightDiffuseCoeff=light.diffuse,
                lightSpecularCoeff=light.specular, shadow=int(light.shadows), renderer=p.ER_TINY_RENDERER,
                physicsClientId=self.client)
        rgba = np.asarray(rgba, dtype=np.uint8).reshape(h, w, 4)
        seg = np.asarray(seg, dtype=np.int32).reshape(h, w)
        zbuf = np.asarray(zbuf, dtype=np.float32).reshape(h, w)
        depth = (f * n / (f - (f - n) * zbuf)).astype(np.float32)
        return rgba, seg, depth

    def render(self, pose: CameraPose, size: tuple[int, int] | None = None,
               effects: ImageEffects | None = None) -> Frame:
        """The whole frame, at full resolution or scaled to ``size = (w, h)``."""
        k = self.intrinsics
        return self.render_roi(pose, (0, 0, k.width, k.height), size, effects)

    def region_around(self, box: Box, margin: int) -> tuple[int, int, int, int] | None:
        """The whole-pixel region (x0, y0, x1, y1) covering ``box`` plus ``margin`` px, clipped to the
        image; ``None`` when nothing of it is inside."""
        k = self.intrinsics
        x0, y0 = max(0, int(math.floor(box[0])) - margin), max(0, int(math.floor(box[1])) - margin)
        x1, y1 = min(k.width, int(math.ceil(box[2])) + margin), min(k.height, int(math.ceil(box[3])) + margin)
        return (x0, y0, x1, y1) if x1 > x0 and y1 > y0 else None

    def ids_and_depth(self, pose: CameraPose, roi: tuple[int, int, int, int]) -> tuple[np.ndarray, np.ndarray]:
        """Body ids (-1: nothing) and z-depth (m, along the optical axis) at each pixel centre of
        the full-resolution region ``roi`` (no sky, ground shading or anti-aliasing: one sample
        per pixel)."""
        x0, y0, x1, y1 = roi
        _, seg, depth = self._raw(pose, roi, (x1 - x0, y1 - y0))
        return seg, depth

    def exact_box(self, pose: CameraPose, approx: Box, body_id: int, min_depth: float, margin: int = 2
                  ) -> ExactBox | None:
        """The target's exact box and visible pixel count from the segmentation mask of a
        small render around its projected box ``approx``; ``None`` when no pixel of
        ``body_id`` is visible (fully occluded or sub-pixel)."""
        region = self.region_around(approx, margin)
        if region is None:
            return None
        x0, y0, _, _ = region
        seg, depth = self.ids_and_depth(pose, region)
        mask = seg == body_id
        count = int(mask.sum())
        if count == 0:
            return None
        rows = np.flatnonzero(mask.any(axis=1))
        cols = np.flatnonzero(mask.any(axis=0))
        front = (seg >= 0) & ~mask & (depth < min_depth)
        occluders = tuple(int(b) for b in np.unique(seg[front])) if front.any() else ()
        return ExactBox((float(x0 + cols[0]), float(y0 + rows[0]), float(x0 + cols[-1] + 1), float(y0 + rows[-1] + 1)),
                        count, occluders)
