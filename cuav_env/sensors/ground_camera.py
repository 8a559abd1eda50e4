"""The ground pan-tilt camera (SPEC: a ground radar "and optionally a ground PTZ camera" gives the cue).

A long-lens camera on a rate-limited pan/tilt head beside the radar. Each control step the head
turns towards the pipeline's belief about the target (a radar cue or a track: it never reads the
truth), at most ``pan_rate_deg_s`` / ``tilt_rate_deg_s``; it starts each episode at its home direction
and holds still while there is no belief. Frames come at ``fps``: the env measures the target's box in
its full-resolution image on a small render's mask (trees, buildings and terrain hide it), the detector
model turns that into detections, and the encoders report pan and tilt with a per-episode bias and
white noise (:class:`GroundCameraReading`, what the pipeline gets). The lens has one focal length
(``hfov_deg``): zoom is not modelled; the head has rate limits only (no acceleration, no settling).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from cuav_env.camera_config import CameraConfig, GroundCameraConfig
from cuav_env.sensor_inputs import GroundCameraInput
from cuav_env.sensors.camera import Camera, CameraPose, FrameClock, ImageEffects
from cuav_env.truth import Truth
from perception.camera_model import Intrinsics
from perception.geometry import wrap_angle
from perception.pipeline.ground_camera import ground_camera_pose
from perception.pipeline.records import GroundCameraReading


class GroundCamera:
    """The head's state (true pan and tilt), its camera for projecting and rendering, its frame clock."""

    def __init__(self, client: int, config: GroundCameraConfig, position: np.ndarray | None = None):
        """``position``: where the camera stands in the world (default ``config.position`` as it is; the
        env passes it lifted above the terrain and obstacles under it)."""
        if not isinstance(config, GroundCameraConfig):
            raise ValueError(f"config: {config!r} is not allowed; expected a GroundCameraConfig")
        self.config = config
        self.camera = Camera(client, CameraConfig(width=config.width, height=config.height, hfov_deg=config.hfov_deg,
                                                  fps=config.fps, tilt_deg=0.0, mount="fixed", offset=(0.0, 0.0, 0.0),
                                                  near=1.0, far=config.far))
        self.position = np.asarray(config.position if position is None else position, dtype=float).reshape(3)
        self._tilt_lo, self._tilt_hi = (math.radians(v) for v in config.tilt_limits_deg)
        self.reset(np.random.default_rng(0))

    @property
    def intrinsics(self) -> Intrinsics:
        return self.camera.intrinsics

    def reset(self, rng: np.random.Generator) -> None:
        """Back to the home direction; ``rng`` is this camera's own generator for the episode (its encoder
        biases now, its readings' noise and its frames' detector draws later), so the other sensors draw
        the same noise with the camera as without it."""
        if not isinstance(rng, np.random.Generator):
            raise ValueError(f"rng: {rng!r} is not allowed; expected a numpy.random.Generator")
        c = self.config
        self.rng = rng
        self.pan, self.tilt = math.radians(c.home_pan_deg), math.radians(c.home_tilt_deg)
        self._bias = rng.standard_normal(2) * math.radians(c.pointing_bias_std_deg)
        self._frames = FrameClock()

    def due(self, t: float) -> bool:
        """Whether a frame is due at ``t`` (frames at k / fps); taking it moves the clock on."""
        return self._frames.due(t, self.config.fps)

    def pose(self) -> CameraPose:
        """The camera's true pose (for projecting and rendering): the pipeline's pose of an exact reading."""
        p = ground_camera_pose(GroundCameraReading(0.0, self.position, self.pan, self.tilt))
        return CameraPose(p.position, p.rotation)

    def reading(self, t: float) -> GroundCameraReading:
        """What the encoders report at ``t``: the true angles plus this episode's bias and fresh noise."""
        noise = self.rng.standard_normal(2) * math.radians(self.config.pointing_noise_std_deg)
        pan = wrap_angle(self.pan + self._bias[0] + noise[0])
        tilt = min(max(self.tilt + self._bias[1] + noise[1], -0.5 * math.pi), 0.5 * math.pi)
        return GroundCameraReading(float(t), self.position.copy(), float(pan), float(tilt))

    def point_at(self, target: np.ndarray | None, dt: float) -> None:
        """Turn towards the world point ``target`` for ``dt`` seconds at the head's rates (None: hold still)."""
        if not (isinstance(dt, int | float) and not isinstance(dt, bool) and dt > 0):
            raise ValueError(f"dt: {dt!r} is not allowed; expected a number > 0 (s)")
        if target is None:
            return
        c = self.config
        point = np.asarray(target, dtype=float).reshape(-1)
        if point.shape != (3,) or not np.all(np.isfinite(point)):
            raise ValueError(f"target: {target!r} is not allowed; expected 3 finite numbers (m) or None")
        d = point - self.position
        horizontal = math.hypot(d[0], d[1])
        if horizontal < 1e-6 and abs(d[2]) < 1e-6:
            return
        want_pan, want_tilt = math.atan2(d[1], d[0]), math.atan2(d[2], horizontal)
        step_pan = math.radians(c.pan_rate_deg_s) * dt
        step_tilt = math.radians(c.tilt_rate_deg_s) * dt
        self.pan = wrap_angle(self.pan + float(np.clip(wrap_angle(want_pan - self.pan), -step_pan, step_pan)))
        want_tilt = min(max(want_tilt, self._tilt_lo), self._tilt_hi)
        self.tilt += float(np.clip(want_tilt - self.tilt, -step_tilt, step_tilt))

    def info(self, frame: GroundFrame | None) -> dict[str, Any]:
        """The head now and ``frame``'s truth of the target (None before the first frame), for an env's info."""
        seen = frame.truth if frame is not None else None
        shot = None
        if seen is not None:
            shot = {"t": seen.t, "box": list(seen.box) if seen.box is not None else None, "in_view": seen.in_view,
                    "distance": seen.distance, "visible_fraction": seen.visible_fraction}
        return {"pan_deg": math.degrees(self.pan), "tilt_deg": math.degrees(self.tilt), "frame": shot}


@dataclass(frozen=True, eq=False)
class GroundFrame:
    """One ground-camera frame as the env hands it to the estimator: the camera, its pose and the truth
    seen through it at the frame's time, and the image effects for any crop rendered from it."""

    camera: GroundCamera
    pose: CameraPose
    truth: Truth
    effects: ImageEffects | None = None
    others: tuple[Truth, ...] = ()  # the other intruders seen through it (EnvConfig.other_targets)
    drawn: GroundCameraInput | None = None
    """The frame's detections and encoder reading when they were drawn already (one camera read by several
    pipelines, each with its own truth ids: :class:`~cuav_env.envs.team.TeamPursuitEnv`); None: the
    estimator draws them."""
