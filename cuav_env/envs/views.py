"""What ``render()`` shows: the onboard image with overlays, or a third-person chase view."""

from __future__ import annotations

import math

import cv2
import numpy as np

from cuav_env.envs.truth import Truth
from cuav_env.sensors.camera import Camera, CameraPose
from perception.camera_model import Intrinsics

BOX_COLOR = (255, 60, 40)


def draw_overlay(rgb: np.ndarray, truth: Truth, intrinsics: Intrinsics, size: tuple[int, int]) -> np.ndarray:
    """Draw the target's box (scaled from full resolution) and a status line."""
    img = np.ascontiguousarray(rgb)
    w, h = size
    sx, sy = w / intrinsics.width, h / intrinsics.height
    if truth.box is not None:
        x0, y0, x1, y1 = truth.box
        pad = 3  # keep tiny boxes visible
        cv2.rectangle(img, (int(x0 * sx) - pad, int(y0 * sy) - pad), (int(math.ceil(x1 * sx)) + pad,
                      int(math.ceil(y1 * sy)) + pad), BOX_COLOR, 1, cv2.LINE_AA)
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
