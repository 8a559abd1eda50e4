"""What ``render()`` shows: the onboard image with overlays, or a third-person chase view."""

from __future__ import annotations

import math
from collections.abc import Sequence

import cv2
import numpy as np

from cuav_env.sensors.camera import Camera, CameraPose, ImageEffects
from cuav_env.truth import Truth
from perception.camera_model import Intrinsics

BOX_COLOR = (255, 60, 40)
TRUTH_COLOR = (60, 220, 90)
OTHER_TARGET_COLOR = (255, 210, 40)


def _box(img: np.ndarray, box: tuple[float, ...], sx: float, sy: float, color: tuple[int, int, int], pad: int
         ) -> None:
    x0, y0, x1, y1 = box
    cv2.rectangle(img, (int(x0 * sx) - pad, int(y0 * sy) - pad), (int(math.ceil(x1 * sx)) + pad,
                  int(math.ceil(y1 * sy)) + pad), color, 1, cv2.LINE_AA)


def draw_overlay(rgb: np.ndarray, truth: Truth, intrinsics: Intrinsics, size: tuple[int, int],
                 detection: tuple[float, float, float, float] | None = None,
                 others: Sequence[tuple[float, float, float, float]] = ()) -> np.ndarray:
    """Draw the detection box (red; the truth box in green when it differs), the other intruders' truth
    boxes (yellow) and a status line."""
    img = np.ascontiguousarray(rgb)
    w, h = size
    sx, sy = w / intrinsics.width, h / intrinsics.height
    for box in others:
        _box(img, box, sx, sy, OTHER_TARGET_COLOR, 5)
    if detection is not None:
        _box(img, detection, sx, sy, BOX_COLOR, 3)  # padded so tiny boxes stay visible
    if truth.box is not None and truth.box != detection:
        _box(img, truth.box, sx, sy, TRUTH_COLOR, 5)
    text = f"t={truth.t:5.1f}s  range={truth.distance:5.1f}m  az={math.degrees(truth.azimuth):+5.1f}  " \
           f"el={math.degrees(truth.elevation):+5.1f}"
    cv2.putText(img, text, (6, h - 8), cv2.FONT_HERSHEY_SIMPLEX, 0.4 * max(1.0, w / 640), (255, 255, 255), 1,
                cv2.LINE_AA)
    return img


def chase_view(camera: Camera, truth: Truth, size: tuple[int, int]) -> np.ndarray:
    """A camera 6 m behind and 2.5 m above the observer, looking at the target."""
    obs = np.asarray(truth.observer.position)
    tgt = np.asarray(truth.target.position)
    los = tgt - obs
    horiz = np.array([los[0], los[1], 0.0])
    n = float(np.linalg.norm(horiz))
    back = horiz / n if n > 1e-6 else np.array([math.cos(truth.observer_yaw), math.sin(truth.observer_yaw), 0.0])
    eye = obs - 6.0 * back + np.array([0.0, 0.0, 2.5])
    look = obs + 0.35 * los
    fwd = look - eye
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right /= max(float(np.linalg.norm(right)), 1e-9)
    down = np.cross(fwd, right)
    pose = CameraPose(eye, np.column_stack([right, down, fwd]))
    return camera.render(pose, size=size).rgb


def crop_around(camera: Camera, pose: CameraPose, box: tuple[float, float, float, float], out: int,
                effects: ImageEffects | None = None, min_side: int = 24, scale: float = 2.0) -> np.ndarray:
    """A square region ``scale`` x the box around ``box``, rendered at *full* resolution (an
    ROI of the full frame, with the frame's weather), resized to ``out`` x ``out``: what a
    detector crop of the real frame contains."""
    k = camera.intrinsics
    x0, y0, x1, y1 = box
    side = int(max(min_side, scale * max(x1 - x0, y1 - y0)))
    side = min(side, k.width, k.height)
    cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
    rx0 = int(min(max(0, round(cx - side / 2)), k.width - side))
    ry0 = int(min(max(0, round(cy - side / 2)), k.height - side))
    crop = camera.render_roi(pose, (rx0, ry0, rx0 + side, ry0 + side), effects=effects).rgb
    interp = cv2.INTER_NEAREST if side < out else cv2.INTER_AREA
    return cv2.resize(crop, (out, out), interpolation=interp)


def target_crop(camera: Camera, pose: CameraPose, truth: Truth, out: int = 160,
                effects: ImageEffects | None = None) -> np.ndarray | None:
    """:func:`crop_around` the true box, or ``None`` when the target is out of view."""
    if truth.box is None:
        return None
    return crop_around(camera, pose, truth.box, out, effects)


def _paste(img: np.ndarray, inset: np.ndarray, x: int, y: int, label: str) -> None:
    h, w = inset.shape[:2]
    img[y:y + h, x:x + w] = inset
    cv2.rectangle(img, (x - 1, y - 1), (x + w, y + h), (255, 255, 255), 1)
    cv2.putText(img, label, (x + 3, y + 12), cv2.FONT_HERSHEY_SIMPLEX, 0.35, (255, 255, 255), 1, cv2.LINE_AA)


def demo_frame(camera: Camera, pose: CameraPose, truth: Truth, size: tuple[int, int] = (960, 540),
               effects: ImageEffects | None = None, detection: tuple[float, float, float, float] | None = None,
               ground: tuple[Camera, CameraPose, Truth, ImageEffects | None] | None = None,
               others: Sequence[tuple[float, float, float, float]] = ()) -> np.ndarray:
    """Onboard view with the boxes drawn (``others``: the other intruders' truth boxes), a full-resolution crop
    of the target (top right) and a chase view of both drones (bottom right); with ``ground`` (the ground
    camera, and the pose, truth and image effects of its latest frame) also that camera's full-resolution crop
    of the target (top left)."""
    w, h = size
    img = draw_overlay(camera.render(pose, size=size, effects=effects).rgb, truth, camera.intrinsics, size,
                       detection=detection, others=others)
    side = h // 3
    crop = target_crop(camera, pose, truth, out=side, effects=effects)
    if crop is not None:
        _paste(img, crop, w - side - 8, 8, "target, 1080p crop")
    if ground is not None:
        g_camera, g_pose, g_truth, g_effects = ground
        g_crop = target_crop(g_camera, g_pose, g_truth, out=side, effects=g_effects)
        if g_crop is not None:
            _paste(img, g_crop, 8, 8, f"ground camera, {g_truth.distance:.0f} m")
    cw, ch = w // 4, h // 4
    _paste(img, chase_view(camera, truth, (cw, ch)), w - cw - 8, h - ch - 24, "chase view")
    return img


def labelled(tile: np.ndarray, text: str) -> np.ndarray:
    """``tile`` with ``text`` written at its top left (white; scaled with the tile's width), in place."""
    cv2.putText(tile, text, (6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.4 * max(1.0, tile.shape[1] / 640), (255, 255, 255),
                1, cv2.LINE_AA)
    return tile


def tile_two_across(tiles: Sequence[np.ndarray]) -> np.ndarray:
    """Equal-sized images tiled two across (one alone as it is), the last row padded with black."""
    tiles = list(tiles)
    cols = 1 if len(tiles) == 1 else 2
    while len(tiles) % cols:
        tiles.append(np.zeros_like(tiles[0]))
    rows = [np.concatenate(tiles[r:r + cols], axis=1) for r in range(0, len(tiles), cols)]
    return np.concatenate(rows, axis=0)

