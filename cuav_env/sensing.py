"""Sensor-based estimation: simulated sensors -> :class:`perception.pipeline.Perception` -> :class:`Estimate`.

:class:`SensorEstimator` is the ``perception="classical"`` :class:`~cuav_env.estimation.Estimator`.
It owns the observer's navigation sensors (GNSS + attitude), the detector model, an optional
ground radar and a perception pipeline, and looks at the truth *only* to drive those sensors:

* navigation sensors get the true observer pose every step (they add their noise, bias, rate and
  latency); the pipeline sees their readings;
* gimbal encoders: the camera's rotation relative to the body is read exactly (real encoders are
  precise); the pipeline composes it with the *measured* body attitude, so the camera attitude
  error equals the attitude sensor's error;
* the detector model turns the exact truth box (segmentation mask, visible fraction, truncation)
  into detections with jitter, misses and false alarms, with the env's random generator;
* the radar scans the true target position at its own rate;
* velocity aiding: the observer's autopilot knows its velocity well (GNSS Doppler and inertial
  sensors, which :mod:`cuav_env.sensors.gnss_imu` does not model); it is modelled here as the true
  velocity plus white noise of σ ``velocity_std`` ("auto": 0 with ideal GNSS, 0.02 m/s for RTK-class,
  0.1 m/s otherwise; None: no aiding, the own position then comes from the GNSS fixes alone).

Frames come at the camera's ``fps``. With ``time_alignment="interpolate"`` (default) a frame is
processed one control step after it was taken, when the navigation readings around its time stamp
have arrived (GNSS and attitude have 20 ms latency with the ``consumer`` preset), and the reading
is interpolated to the frame's stamp (SPEC §4: time-align by interpolation); the estimate is the
track predicted to the current time. ``"hold"`` processes each frame at once with the newest
available reading (no delay, a timing error of up to one reading period plus the latency).

The estimate: the best trusted track (see :mod:`perception.pipeline`) predicted to now, relative to
the observer's *estimated* position and heading; without one, a radar cue (a tentative radar track)
so a policy can fly to it; otherwise nothing (``has_track`` False).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from cuav_env.camera_config import GroundCameraConfig
from cuav_env.estimation import (
    TARGET_ID,
    UNKNOWN3,
    Estimate,
    heading_std,
    other_target_id,
    world_to_heading,
)
from cuav_env.sensor_inputs import CameraFrame, GroundCameraInput, SensorInputs
from cuav_env.sensors.camera import Camera, CameraPose, FrameClock, ImageEffects
from cuav_env.sensors.detector import DetectorConfig, DetectorModel, TruthBox
from cuav_env.sensors.gnss_imu import NavigationConfig, NavigationSensors
from cuav_env.sensors.ground_camera import GroundFrame
from cuav_env.sensors.radar import Radar, RadarConfig
from cuav_env.surrogate import SurrogateModels, placeholder_patches
from cuav_env.truth import Truth
from perception.angles import angles_to_pixel
from perception.data import clipped_patch_region
from perception.distance.classical import ClassicalDistance
from perception.geometry import R_FLU_FROM_OPTICAL, Mount, matrix_to_euler, quat_to_matrix
from perception.pipeline import (
    DistanceEstimator,
    NavigationNoise,
    NavSample,
    PayloadClassifier,
    Perception,
    PerceptionConfig,
)
from perception.types import Detection, ImagePatch

__all__ = ["TARGET_RCS_M2", "CameraFrame", "GroundCameraInput", "SensorEstimator", "SensorInputs", "navigation_noise"]


SAME_DRONE_M = 5.0
"""A track this close to the reported one is taken for the same drone by :meth:`SensorEstimator.known_drones`."""

VELOCITY_STD_CONSUMER = 0.1
"""σ (m/s) of the autopilot's velocity estimate with consumer GNSS (Doppler velocity, typical 0.05–0.1 m/s)."""
VELOCITY_STD_RTK = 0.02
"""σ (m/s) of the velocity estimate with RTK-class GNSS."""

TARGET_RCS_M2: dict[str, float] = {"phantom": 0.05, "quadrotor": 0.08, "inspire": 0.15, "mavic": 0.02,
                                   "fpv": 0.02}
"""Assumed radar cross-sections (m²) per target type: typical published X-band values for small
multirotors (0.01–0.1 m², growing with size and metal content). A modelling choice, not a measurement."""


DESIGNATION_STREAM_TAG = 0x44455349  # "DESI"
"""Tags the designation error's :func:`side_stream`."""


def side_stream(rng: np.random.Generator, tag: int) -> np.random.Generator:
    """A generator seeded from ``rng``'s current state and ``tag``, for draws that an option adds: taking it
    neither advances ``rng`` nor spawns from it (``Generator.spawn`` would move its seed sequence's child counter,
    and so every stream spawned after it, in this episode and, without a new seed, the next ones)."""
    words: list[int] = []

    def collect(value: Any) -> None:
        if isinstance(value, dict):
            for v in value.values():
                collect(v)
        elif isinstance(value, int | np.integer) and not isinstance(value, bool):
            words.append(int(value) % (1 << 128))
        elif isinstance(value, np.ndarray):
            words.extend(int(v) for v in value.ravel())

    collect(rng.bit_generator.state)
    return np.random.default_rng(np.random.SeedSequence([*words, tag]))


def navigation_noise(config: NavigationConfig) -> NavigationNoise:
    """The σ the pipeline assumes for a navigation preset: white noise and bias in quadrature, and how the GNSS
    bias moves (so the pipeline can report the own-position error that filtering does not remove)."""
    g, a = config.gnss, config.attitude
    return NavigationNoise(
        horizontal_std=math.hypot(g.horizontal_std, g.bias_std_horizontal),
        vertical_std=math.hypot(g.vertical_std, g.bias_std_vertical),
        roll_std_deg=math.hypot(a.roll_std_deg, a.roll_pitch_bias_std_deg),
        pitch_std_deg=math.hypot(a.pitch_std_deg, a.roll_pitch_bias_std_deg),
        yaw_std_deg=math.hypot(a.yaw_std_deg, a.yaw_bias_std_deg),
        gnss_bias_model=g.bias_model,
        gnss_bias_walk_horizontal=g.bias_walk_horizontal,
        gnss_bias_walk_vertical=g.bias_walk_vertical,
        gnss_bias_std_horizontal=g.bias_std_horizontal,
        gnss_bias_std_vertical=g.bias_std_vertical,
        gnss_bias_time_constant_s=g.bias_time_constant_s,
    )


def _config(cls: type, value: Any, field: str) -> Any:
    if isinstance(value, cls):
        return value
    if isinstance(value, str):
        return cls.preset(value, field=field)
    if isinstance(value, Mapping):
        return cls.from_dict(value, path=field)
    raise ValueError(f"{field}: {value!r} is not allowed; expected a {cls.__name__}, a preset name "
                     f"{sorted(cls.PRESETS)} or a mapping")


class SensorEstimator:
    """``perception="classical"``: navigation sensors, detector model, ground radar and a Perception pipeline.

    ``navigation``, ``detector`` and ``radar`` are preset names, configs or mappings (``radar=None``:
    no radar). ``perception`` configures the pipeline; its assumed navigation noise is replaced by
    the navigation preset's (the pipeline knows its sensors' data sheet). ``distance`` and
    ``payload`` plug learned models into the pipeline. ``ground_camera`` (its config) sets the encoder σ
    the pipeline assumes for a ground camera's frames, which :meth:`update` takes as ``ground``.
    ``other_target_rcs``: the radar cross-sections of the other intruders whose truths :meth:`update`
    takes as ``others``. ``designate_target``: at each reset, hand the pipeline the target's start position
    and velocity as the operator's designation (:meth:`Perception.designate`), so that it follows that
    intruder among several; ``designation_std`` (σ per axis of its position, m, and velocity, m/s) makes it
    off by an error drawn once per episode from a :func:`side_stream` of ``rng`` (which neither draws from
    ``rng`` nor spawns from it, so every other draw and stream of the episode and the next stays the same).
    """

    def __init__(self, navigation: NavigationConfig | str | Mapping = "consumer",
                 detector: DetectorConfig | str | Mapping | Sequence[DetectorConfig | str | Mapping] = "default",
                 radar: RadarConfig | str | Mapping | None = "default",
                 perception: PerceptionConfig | str | Mapping | None = None, *, target_rcs: float = 0.05,
                 time_alignment: str = "interpolate", velocity_std: float | str | None = "auto",
                 distance: DistanceEstimator | None = None, payload: PayloadClassifier | None = None,
                 surrogate: SurrogateModels | None = None, ground_camera: GroundCameraConfig | None = None,
                 other_target_rcs: Sequence[float] = (), designate_target: bool = False,
                 designation_std: tuple[float, float] = (0.0, 0.0)):
        if time_alignment not in ("interpolate", "hold"):
            raise ValueError(f"time_alignment: {time_alignment!r} is not allowed; choose one of "
                             "['interpolate', 'hold']")
        if isinstance(target_rcs, bool) or not isinstance(target_rcs, int | float) or not target_rcs > 0:
            raise ValueError(f"target_rcs: {target_rcs!r} is not allowed; expected a number > 0 (m²)")
        self.navigation_config: NavigationConfig = _config(NavigationConfig, navigation, "navigation")
        specs = list(detector) if isinstance(detector, list | tuple) else [detector]
        self.detectors = [DetectorModel(_config(DetectorConfig, d, "detector")) for d in specs]
        self.detector = self.detectors[0]  # with several, one is drawn per episode
        self.radar_config: RadarConfig | None = None if radar is None else _config(RadarConfig, radar, "radar")
        pcfg = PerceptionConfig() if perception is None else _config(PerceptionConfig, perception, "perception")
        pcfg = pcfg.replace(navigation=navigation_noise(self.navigation_config))
        if ground_camera is not None:  # the pipeline knows the head's data sheet too
            pcfg = pcfg.replace(ground_pointing_std_deg=ground_camera.pointing_std_deg)
        self.perception_config = pcfg
        if surrogate is not None:
            if distance is not None or payload is not None:
                raise ValueError("surrogate: is not allowed beside distance or payload models; it is both")
            distance, payload = surrogate.distance, surrogate.payload
            # a false alarm is ranged as the pipeline's own classical method would
            surrogate.fallback = ClassicalDistance(self.perception_config.distance)
        self.surrogate = surrogate
        self.perception = Perception(self.perception_config, distance=distance, payload=payload)
        # plugged-in models look at pixels: render each detection's full-resolution patch then
        self.needs_crops = (distance is not None or payload is not None) and surrogate is None
        self.target_rcs = float(target_rcs)
        self.other_target_rcs = tuple(float(v) for v in other_target_rcs)
        self.designate_target = bool(designate_target)
        if (not isinstance(designation_std, Sequence) or len(designation_std) != 2
                or not all(isinstance(v, int | float) and not isinstance(v, bool) and v >= 0 for v in designation_std)):
            raise ValueError(f"designation_std: {designation_std!r} is not allowed; expected (position σ m, "
                             "velocity σ m/s), each >= 0")
        self.designation_std = (float(designation_std[0]), float(designation_std[1]))
        self.designation: tuple[np.ndarray, np.ndarray] | None = None
        """The episode's designation (world position and velocity handed to the pipeline), None without one."""
        self.time_alignment = time_alignment
        self.velocity_std = self._velocity_std(velocity_std)
        placeholder = np.random.default_rng(0)  # replaced by the env's generator at reset
        self.nav = NavigationSensors(self.navigation_config, placeholder)
        self.radar = Radar(self.radar_config, placeholder) if self.radar_config is not None else None
        self.rng = placeholder
        self.last_inputs: SensorInputs | None = None
        self._reset_state()

    def _velocity_std(self, value: float | str | None) -> float | None:
        if value is None:
            return None
        if value == "auto":
            h = self.navigation_config.gnss.horizontal_std
            return 0.0 if h == 0 else (VELOCITY_STD_RTK if h < 0.1 else VELOCITY_STD_CONSUMER)
        if isinstance(value, bool) or not isinstance(value, int | float) or not value >= 0:
            raise ValueError(f"velocity_std: {value!r} is not allowed; expected a number >= 0 (m/s), 'auto' or None")
        return float(value)

    def _reset_state(self) -> None:
        self._pending: tuple[float, list[Detection], Mount, list[ImagePatch] | None, Truth, tuple[Truth, ...]
                             ] | None = None
        self._frames = FrameClock()
        self._last_fix_t = -math.inf
        self.last_inputs = None
        self._reported_id: int | None = None

    def reset(self, rng: np.random.Generator, truth: Truth) -> None:
        """New episode: sensors draw their per-episode biases from ``rng``; the pipeline forgets everything."""
        if not isinstance(rng, np.random.Generator):
            raise ValueError(f"rng: {rng!r} is not allowed; expected a numpy.random.Generator")
        self.rng = rng
        if len(self.detectors) > 1:
            self.detector = self.detectors[int(rng.integers(len(self.detectors)))]
        self.nav.reset(rng)
        if self.radar is not None:
            self.radar.reset(rng)
        if self.surrogate is not None:
            self.surrogate.reset(rng)
        self.perception.reset()
        self.designation = None
        if self.designate_target:
            position = np.array(truth.target.position, dtype=float)
            velocity = np.array(truth.target.velocity, dtype=float)
            if self.designation_std != (0.0, 0.0):
                errors = side_stream(rng, DESIGNATION_STREAM_TAG)
                position += errors.normal(0.0, self.designation_std[0], 3)
                velocity += errors.normal(0.0, self.designation_std[1], 3)
            self.designation = (position, velocity)
            self.perception.designate(truth.t, position, velocity)
        self._reset_state()

    # ---- sensors -------------------------------------------------------------------------
    @staticmethod
    def encoder_mount(truth: Truth, camera: Camera, cam_pose: CameraPose) -> Mount:
        """The camera's mount as the gimbal encoders report it: rotation relative to the body, fixed offset."""
        r_body = quat_to_matrix(np.asarray(truth.observer.quaternion, dtype=float))
        roll, pitch, yaw = matrix_to_euler(r_body.T @ cam_pose.rotation @ R_FLU_FROM_OPTICAL.T)
        return Mount(tuple(float(v) for v in camera.config.offset), float(roll), float(pitch), float(yaw))

    def _detect(self, truth: Truth, camera: Camera, rng: np.random.Generator | None = None,
                others: Sequence[Truth] = ()) -> list[Detection]:
        k = camera.intrinsics
        boxes = []
        for truth_id, tr in ((TARGET_ID, truth), *((other_target_id(i), o) for i, o in enumerate(others))):
            if tr.box is not None:
                boxes.append(TruthBox(truth_id, tuple(float(v) for v in tr.box), float(tr.visible_fraction),
                                      bool(tr.truncated)))
        return self.detector.detect(boxes, truth.t, (k.width, k.height), self.rng if rng is None else rng)

    # ---- one step ------------------------------------------------------------------------
    def _patches(self, dets: list[Detection], camera: Camera, cam_pose: CameraPose,
                 effects: ImageEffects | None) -> list[ImagePatch]:
        k = camera.intrinsics
        out = []
        for det in dets:
            x0, y0, x1, y1 = clipped_patch_region(det.box, k.width, k.height)
            pixels = camera.render_roi(cam_pose, (x0, y0, x1, y1), effects=effects).rgb
            out.append(ImagePatch(pixels, float(x0), float(y0), det.box))
        return out

    def update(self, truth: Truth, camera: Camera, cam_pose: CameraPose,
               effects: ImageEffects | None = None, ground: GroundFrame | None = None,
               others: Sequence[Truth] = ()) -> Estimate:
        """Drive the sensors with this step's truth, run the pipeline, return the belief at ``truth.t``.
        ``ground``: a ground-camera frame taken at this step; ``others``: the other intruders' truths."""
        if len(others) != len(self.other_target_rcs):
            raise ValueError(f"others: {len(others)} truths given; this estimator was built for "
                             f"{len(self.other_target_rcs)} other targets (other_target_rcs)")
        t = truth.t
        obs = truth.observer
        self.nav.update(t, obs.position, obs.quaternion)
        velocity = None
        if self.velocity_std is not None:
            v = np.asarray(obs.velocity, dtype=float)
            if self.velocity_std > 0:
                v = v + self.rng.standard_normal(3) * self.velocity_std
            velocity = (t, v, self.velocity_std)
            self.perception.add_velocity(*velocity)
        fix = None
        latest = self.nav.latest(t)
        if latest is not None and latest.t_stamp > self._last_fix_t:
            self._last_fix_t = latest.t_stamp
            fix = (latest.t_stamp, np.asarray(latest.position_world_estimate, dtype=float))
            self.perception.add_fix(*fix)
        captured = None
        if self._frames.due(t, camera.config.fps):
            dets = self._detect(truth, camera, others=others)
            crops = self._patches(dets, camera, cam_pose, effects) if self.needs_crops and dets else None
            captured = (t, dets, self.encoder_mount(truth, camera, cam_pose), crops, truth, tuple(others))
        if self.time_alignment == "interpolate":
            todo, self._pending = self._pending, captured
        else:
            todo = captured
        frame, result = None, None
        if todo is not None:
            t_f, dets, mount, crops, frame_truth, frame_others = todo
            reading = self.nav.interpolated(t_f, t_now=t)
            nav = NavSample.from_reading(reading, t_f) if reading is not None else None
            frame = CameraFrame(t_f, dets, nav, camera.intrinsics, mount, crops)
            if self.surrogate is not None:  # the surrogate models read the truth, not pixels
                self.surrogate.begin_frame(t_f, frame_truth.distance, dets, true_centre(frame_truth, camera), others={
                    other_target_id(i): (o.distance, true_centre(o, camera)) for i, o in enumerate(frame_others)})
                crops = placeholder_patches(dets)
            result = self.perception.update(t_f, dets, nav, camera.intrinsics, mount, crops=crops)
        radar_in = None
        coverage = None
        if self.radar is not None and self.radar.due(t):
            targets = [(TARGET_ID, np.asarray(truth.target.position, dtype=float), self.target_rcs)]
            targets += [(other_target_id(i), np.asarray(o.target.position, dtype=float), rcs)
                        for i, (o, rcs) in enumerate(zip(others, self.other_target_rcs, strict=True))]
            scan = self.radar.scan(t, targets)
            radar_in = (t, [d.to_measurement() for d in scan])
            coverage = self.radar.in_coverage
            self.perception.update_radar(t, radar_in[1], coverage)
        ground_in = self._ground_frame(ground) if ground is not None else None
        self.last_inputs = SensorInputs(t, velocity, fix, frame, radar_in, coverage, result, ground_in)
        return self.estimate(t)

    def draw_ground_frame(self, ground: GroundFrame) -> GroundCameraInput:
        """What the pipeline gets from a ground-camera frame: detections drawn by this estimator's detector
        model from the camera's own stream (:meth:`GroundCamera.reset`), full-resolution crops only where the
        pipeline scores pixels with a learned payload classifier, and the encoders' reading. Several
        pipelines sharing one camera feed one draw (``GroundFrame.drawn``)."""
        gc, tr = ground.camera, ground.truth
        dets = self._detect(tr, gc.camera, gc.rng, others=ground.others)
        cfg = self.perception.config
        crops = None
        if self.needs_crops and dets and self.perception.payload is not None and cfg.use_ground_camera \
                and cfg.ground_payload:
            crops = self._patches(dets, gc.camera, ground.pose, ground.effects)
        return GroundCameraInput(tr.t, dets, gc.reading(tr.t), gc.intrinsics, crops)

    def _ground_frame(self, ground: GroundFrame) -> GroundCameraInput:
        """Give a ground-camera frame to the pipeline: its ``drawn`` input, else one drawn now."""
        g = ground.drawn if ground.drawn is not None else self.draw_ground_frame(ground)
        self.perception.update_ground_camera(g.t, g.detections, g.reading, g.intrinsics, crops=g.crops)
        return g

    def known_drones(self, t: float) -> tuple[np.ndarray | None, list[np.ndarray]]:
        """The own-position estimate at ``t`` and the positions of the pipeline's trusted tracks other than the
        one its latest :meth:`estimate` reported and farther than :data:`SAME_DRONE_M` from it (a second track on
        the target is the target). A trusted track that is not reported is not the target: the selector reports
        a trusted track whenever one may be the target. Beliefs, not the truth."""
        own = self.perception.own_state(t)
        reported = next((tr for tr in self.perception.tracks.tracks if tr.id == self._reported_id), None)
        here = reported.state_at(t)[0][:3] if reported is not None else None
        others = []
        for tr in self.perception.trusted_tracks():
            x = tr.state_at(t)[0][:3]
            if here is None or (tr.id != reported.id and float(np.linalg.norm(x - here)) > SAME_DRONE_M):
                others.append(x)
        return (own[0] if own is not None else None), others

    def estimate(self, t: float) -> Estimate:
        """The pipeline's belief at ``t`` as an :class:`Estimate` (heading frame from the *estimated* pose)."""
        est = self.perception.estimate(t)
        self._reported_id = est.track_id if est is not None else None
        own = self.perception.own_state(t)
        reading = self.nav.interpolated(t, t_now=t)
        yaw = float(reading.yaw) if reading is not None else 0.0
        own_pos, own_vel = (own[0], own[1]) if own is not None else (np.zeros(3), np.zeros(3))
        # the observer's own part as the navigation believes it, in the same (estimated) heading frame
        own_part = {} if reading is None or own is None else {
            "own_vel_heading": world_to_heading(tuple(own_vel.tolist()), yaw),
            "own_roll": float(reading.roll), "own_pitch": float(reading.pitch)}
        if est is None:
            return Estimate(t=t, has_track=False, in_view=False, pos_std_heading=UNKNOWN3, vel_std_heading=UNKNOWN3,
                            source="none", **own_part)
        track = next((tr for tr in self.perception.tracks.tracks if tr.id == est.track_id), None)
        rel = est.position - own_pos
        rel_v = est.velocity - own_vel
        P = est.covariance
        cam = est.last_camera
        return Estimate(
            t=t, has_track=True, in_view=est.in_view,
            rel_pos_heading=world_to_heading(tuple(rel.tolist()), yaw),
            rel_vel_heading=world_to_heading(tuple(rel_v.tolist()), yaw),
            pos_std_heading=heading_std(P[:3, :3], yaw), vel_std_heading=heading_std(P[3:, 3:], yaw),
            box=est.detection.box if est.detection is not None else None, payload_prob=est.payload_prob,
            position_world=tuple(est.position.tolist()), velocity_world=tuple(est.velocity.tolist()),
            covariance=est.world_covariance, distance=float(cam.rae[0]) if cam is not None else None,
            azimuth=float(cam.rae[1]) if cam is not None else None,
            elevation=float(cam.rae[2]) if cam is not None else None, source=est.source,
            truth_id=track.recent_truth_id if track is not None else None, **own_part)


def true_centre(truth: Truth, camera: Camera) -> tuple[float, float] | None:
    """Where the target's centre images (full-frame pixels), or None when it is behind the camera."""
    if not (abs(truth.azimuth) < math.pi / 2 and abs(truth.elevation) < math.pi / 2):
        return None
    u, v = angles_to_pixel(truth.azimuth, truth.elevation, camera.intrinsics)
    return float(u), float(v)
