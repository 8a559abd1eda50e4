"""The :class:`Perception` orchestrator: gates detections, converts them to measurements, runs the
camera and radar scans of one :class:`~perception.tracking.TrackManager`, keeps the own-position
filter and the per-track beliefs, and reports the trusted tracks (see the package docstring)."""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from collections.abc import Callable, Sequence

import numpy as np

from perception.camera_model import Intrinsics
from perception.distance.classical import ClassicalDistance
from perception.geometry import Mount, Pose
from perception.pipeline.camera import calibrate_range, camera_coverage, convert_detection
from perception.pipeline.config import PerceptionConfig
from perception.pipeline.ground_camera import (
    RepeatGate,
    check_ground_frame,
    convert_ground_detection,
    ground_camera_pose,
)
from perception.pipeline.interfaces import AimingDistanceEstimator, DistanceEstimator, PayloadClassifier
from perception.pipeline.own_state import OwnPosition
from perception.pipeline.payload_belief import fuse_payload, payload_probability
from perception.pipeline.records import (
    CameraObservation,
    GroundCameraReading,
    NavSample,
    PerceptionResult,
    TargetEstimate,
)
from perception.pipeline.selection import TrackSelector
from perception.pipeline.track_info import TrackInfo
from perception.tracking import PositionMeasurement, Track, TrackManager
from perception.types import Detection, ImagePatch
from perception.validation import is_finite_number


class Perception:
    """Detections, navigation and radar -> tracks of targets in the world frame (see :mod:`perception.pipeline`).

    ``distance`` defaults to :class:`~perception.distance.classical.ClassicalDistance` with
    ``config.distance``; ``payload`` is optional (the belief stays 0.5 without it).
    """

    def __init__(self, config: PerceptionConfig | str | None = None, distance: DistanceEstimator | None = None,
                 payload: PayloadClassifier | None = None):
        if isinstance(config, str):
            config = PerceptionConfig.preset(config, field="perception")
        elif config is None:
            config = PerceptionConfig()
        elif not isinstance(config, PerceptionConfig):
            raise ValueError(f"config: {config!r} is not allowed; expected a PerceptionConfig or a preset name "
                             f"{sorted(PerceptionConfig.PRESETS)}")
        if distance is not None and not isinstance(distance, DistanceEstimator):
            raise ValueError(f"distance: {distance!r} is not allowed; expected an object with "
                             "estimate(det, crop, intr) -> (range_m, sigma_m)")
        if payload is not None and not isinstance(payload, PayloadClassifier):
            raise ValueError(f"payload: {payload!r} is not allowed; expected an object with prob_loaded(crop)")
        self.config = config
        self.distance: DistanceEstimator = distance if distance is not None else ClassicalDistance(config.distance)
        self._aimer = (self.distance if config.use_aim_point and isinstance(self.distance, AimingDistanceEstimator)
                       else None)
        self.payload = payload
        self._ground_ranger = ClassicalDistance(config.distance)
        self._selector = TrackSelector(config.designation_gate_m, config.designation_gate_speed_m_s,
                                       config.designation_gate_max_m)
        self.reset()

    def reset(self) -> None:
        """Forget every track, the own-position filter and the payload beliefs."""
        tcfg = self.config.tracker
        if self.config.accel_std is not None:
            tcfg = tcfg.replace(kalman=tcfg.kalman.replace(accel_std=self.config.accel_std))
        if self.config.motion is not None:
            tcfg = tcfg.replace(kalman=tcfg.kalman.replace(motion=self.config.motion))
        if self.config.range_correlated_share > 0:
            tcfg = tcfg.replace(kalman=tcfg.kalman.replace(correlation_time_s=self.config.range_correlation_time_s))
        self.tracks = TrackManager(tcfg)
        self._info: dict[int, TrackInfo] = {}
        self._own = OwnPosition(self.config.navigation, self.config.own_accel_std, self.config.own_filter)
        self._selector.reset()
        self._last_frame_t = -math.inf
        self._ground_repeats = RepeatGate()

    # ---- own position ---------------------------------------------------------------------
    def add_fix(self, t: float, position: np.ndarray) -> None:
        """A GNSS fix of the observer's body position (world ENU, m) stamped ``t``, for the own filter."""
        z = np.asarray(position, dtype=float).reshape(-1)
        if z.shape != (3,) or not np.all(np.isfinite(z)) or not math.isfinite(t):
            raise ValueError(f"add_fix: ({t!r}, {position!r}) is not allowed; expected a finite time and 3 numbers")
        self._own.add_fix(float(t), z)

    def add_velocity(self, t: float, velocity: np.ndarray, std: float | np.ndarray) -> None:
        """The observer's measured velocity (world ENU, m/s) with σ ``std`` (m/s, scalar or per axis)."""
        v = np.asarray(velocity, dtype=float).reshape(-1)
        sd = np.broadcast_to(np.asarray(std, dtype=float), (3,))
        if v.shape != (3,) or not np.all(np.isfinite(v)) or not math.isfinite(t) or np.any(~(sd >= 0)):
            raise ValueError(f"add_velocity: ({t!r}, {velocity!r}, {std!r}) is not allowed; expected a finite "
                             "time, 3 numbers and σ >= 0")
        self._own.add_velocity(float(t), v, np.diag(np.maximum(sd * sd, 1e-8)))

    def own_state(self, t: float, nav: NavSample | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """(position, velocity, position covariance) of the observer at ``t``: own filter, else ``nav``."""
        return self._own.state(t, nav)

    def own_error_cov(self, t: float) -> np.ndarray | None:
        """Covariance (3x3) of the own-position estimate's actual error at ``t``, the GNSS bias included
        (:meth:`OwnPosition.common_cov`); every estimate carries it as ``own_position_cov``."""
        return self._own.common_cov(t)

    # ---- measurements ---------------------------------------------------------------------
    def camera_pose(self, nav: NavSample, mount: Mount) -> Pose:
        """The camera's world pose as the observer believes it: own-position estimate, measured attitude, mount."""
        own = self.own_state(nav.t, nav)
        assert own is not None
        return mount.camera_pose(Pose.from_euler(own[0], nav.roll, nav.pitch, nav.yaw))

    def convert(self, det: Detection, nav: NavSample, intr: Intrinsics, mount: Mount,
                crop: ImagePatch | None = None, cam: Pose | None = None) -> CameraObservation | None:
        """One detection -> :class:`CameraObservation` (None when its range is unusable); ``cam`` is
        :meth:`camera_pose` when the caller has it already."""
        return convert_detection(det, nav, intr, mount, config=self.config, distance=self.distance,
                                 own_state=self.own_state, tracks=self.tracks.tracks, info=self._info, crop=crop,
                                 cam=cam, aimer=self._aimer)

    # ---- the scans -----------------------------------------------------------------------
    def update(self, t: float, detections: Sequence[Detection], nav: NavSample | None, intrinsics: Intrinsics,
               mount: Mount, radar: Sequence[PositionMeasurement] | None = None,
               crops: Sequence[ImagePatch | None] | None = None,
               radar_coverage: Callable[[np.ndarray], bool] | None = None) -> PerceptionResult:
        """One camera frame at ``t`` (and the radar detections that came with it); returns the trusted tracks.
        ``crops``: the :class:`ImagePatch` of each detection (or None), which the learned models need."""
        if not is_finite_number(t):
            raise ValueError(f"t: {t!r} is not allowed; expected the frame's finite time stamp in seconds")
        if detections is None:
            raise ValueError("detections: None is not allowed; pass [] for a frame without detections")
        if not isinstance(intrinsics, Intrinsics):
            raise ValueError(f"intrinsics: {intrinsics!r} is not allowed; expected an Intrinsics")
        if not isinstance(mount, Mount):
            raise ValueError(f"mount: {mount!r} is not allowed; expected a perception.geometry.Mount")
        if crops is not None and len(crops) != len(detections):
            raise ValueError(f"crops: {len(crops)} crops is not allowed for {len(detections)} detections; "
                             "expected one (or None) per detection")
        radar_ms = list(radar or [])
        radar_t = max((m.t for m in radar_ms), default=-math.inf)
        if radar_ms and radar_t <= t:
            self.update_radar(radar_t, radar_ms, radar_coverage)
        result = PerceptionResult(t)
        if self.config.use_camera and nav is not None:
            if not isinstance(nav, NavSample):
                nav = NavSample.from_reading(nav, t)
            self._camera_scan(t, detections, nav, intrinsics, mount, crops, result)
        if radar_ms and radar_t > t:
            self.update_radar(radar_t, radar_ms, radar_coverage)
        result.tracks = self.trusted_tracks()
        result.best = self.best_track()
        return result

    def _camera_scan(self, t: float, detections: Sequence[Detection], nav: NavSample, intr: Intrinsics,
                     mount: Mount, crops: Sequence[ImagePatch | None] | None, result: PerceptionResult) -> None:
        self._own.note_nav(nav)
        cam = self.camera_pose(nav, mount)
        obs: list[CameraObservation] = []
        crop_of: list[ImagePatch | None] = []
        for i, det in enumerate(detections):
            if not isinstance(det, Detection):
                raise ValueError(f"detections[{i}]: {type(det).__name__} is not allowed; expected a Detection")
            crop = crops[i] if crops is not None else None
            if det.confidence < self.config.min_confidence:
                result.rejected.append(det)
                continue
            o = self.convert(det, nav, intr, mount, crop, cam)
            if o is None:
                result.rejected.append(det)
                continue
            obs.append(o)
            crop_of.append(crop)
        taken = self._scan(t, obs, camera_coverage(cam, intr, self.config, self.distance))
        self._last_frame_t = t
        for tr, k in taken:
            o = obs[k] = dataclasses.replace(obs[k], track_id=tr.id)
            info = self._info_of(tr)
            info.confidences.append(o.detection.confidence)
            info.last_camera, info.last_camera_t = o, t
            calibrate_range(tr, info, o, t, self.config)
            if self.payload is not None and crop_of[k] is not None:
                self._add_payload(info, crop_of[k])
        self._forget_dead()
        result.observations = obs

    def _scan(self, t: float, obs: Sequence[CameraObservation], in_coverage: Callable[[np.ndarray], bool]
              ) -> list[tuple[Track, int]]:
        """One scan of ``obs``' measurements; the (track, index in ``obs``) of each measurement a track took."""
        before = {tr.id: tr.n_updates for tr in self.tracks.tracks}
        self.tracks.step(t, [o.measurement for o in obs], in_coverage)
        by_meas = {id(o.measurement): k for k, o in enumerate(obs)}
        taken = []
        for tr in self.tracks.tracks:
            if tr.n_updates > before.get(tr.id, 0):
                k = _taken(tr, by_meas)
                if k is not None:
                    taken.append((tr, k))
        return taken

    def _info_of(self, tr: Track) -> TrackInfo:
        return self._info.setdefault(tr.id, TrackInfo(deque(maxlen=self.config.confidence_window)))

    def update_radar(self, t: float, measurements: Sequence[PositionMeasurement],
                     in_coverage: Callable[[np.ndarray], bool] | None = None) -> list[Track]:
        """One radar scan at ``t`` (world-frame measurements); returns the trusted tracks."""
        if self.config.use_radar:
            ms = [m for m in measurements if isinstance(m, PositionMeasurement) and m.source == "radar"]
            if len(ms) != len(measurements):
                raise ValueError("measurements: expected PositionMeasurement objects with source 'radar'")
            if self.config.own_position_error == "radar" and ms:
                own = self.own_state(t)
                if own is not None:  # the radar's world position seen from the own-estimate frame
                    ms = [PositionMeasurement(m.t, m.z, m.R_total + own[2], "radar", m.truth_id) for m in ms]
            before = {tr.id: tr.updates_by_source.get("radar", 0) for tr in self.tracks.tracks}
            self.tracks.step(t, ms, in_coverage)
            for tr in self.tracks.tracks:
                if tr.updates_by_source.get("radar", 0) > before.get(tr.id, 0):
                    self._info_of(tr).last_radar_t = t
            self._forget_dead()
        return self.trusted_tracks()

    def update_teammate(self, t: float, measurements: Sequence[PositionMeasurement]) -> list[Track]:
        """Another observer's camera measurements from its frame at ``t``, sent over a datalink: world-frame
        positions whose ``R`` books that observer's own position and attitude errors (its pipeline's default,
        ``own_position_error='camera'``) and whose ``origin`` is its camera, with source ``'teammate'``. They fuse
        into the same tracks and add evidence only, as the ground camera's do: a frame of a teammate's that
        misses a target counts no miss, and they start no track (``TrackManagerConfig.initiate_from``). Late
        stamps are fine (each filter re-orders). Returns the trusted tracks."""
        if not is_finite_number(t):
            raise ValueError(f"t: {t!r} is not allowed; expected the frame's finite time stamp in seconds")
        ms = [m for m in measurements if isinstance(m, PositionMeasurement) and m.source == "teammate"]
        if len(ms) != len(measurements):
            raise ValueError("measurements: expected PositionMeasurement objects with source 'teammate'")
        if self.config.use_teammates and ms:
            if self.config.own_position_error == "radar":
                own = self.own_state(t)
                if own is not None:  # a world position seen from the own-estimate frame, as a radar's is
                    ms = [PositionMeasurement(m.t, m.z, m.R_total + own[2], "teammate", m.truth_id, m.origin)
                          for m in ms]
            self.tracks.step(t, ms, _never)
            self._forget_dead()
        return self.trusted_tracks()

    def update_ground_camera(self, t: float, detections: Sequence[Detection], reading: GroundCameraReading,
                             intrinsics: Intrinsics, crops: Sequence[ImagePatch | None] | None = None
                             ) -> PerceptionResult:
        """One frame of a fixed pan-tilt camera at ``t`` (:mod:`perception.pipeline.ground_camera`): its
        detections fuse into the same tracks as a third source. It adds evidence only: a frame without the
        target counts no miss, and it starts no track (``TrackManagerConfig.initiate_from``), so it cannot
        keep a track alive on its own; a detection counts only when the previous frame had one along nearly
        the same line of sight (``ground_confirm_deg``: a false alarm does not repeat). With ``crops`` and
        ``ground_payload`` the payload classifier scores them too. ``reading`` must be taken within
        :data:`~perception.pipeline.ground_camera.READING_TOLERANCE_S` of ``t``. Returns the converted
        detections and the trusted tracks."""
        check_ground_frame(t, detections, reading, intrinsics, crops)
        result = PerceptionResult(t)
        if self.config.use_ground_camera:
            cam = ground_camera_pose(reading)
            # the classical range (config.distance): the ground lens is far outside a learned regressor's training
            ranger = self._ground_ranger
            obs: list[CameraObservation] = []
            crop_of: list[ImagePatch | None] = []
            seen: list[CameraObservation | None] = []
            for det in detections:
                o = None
                if det.confidence >= self.config.min_confidence:
                    o = convert_ground_detection(det, reading, intrinsics, config=self.config, distance=ranger,
                                                 tracks=self.tracks.tracks, cam=cam)
                seen.append(o)
            repeated = self._ground_repeats.repeated(t, seen, self.config)
            for i, (det, o) in enumerate(zip(detections, seen, strict=True)):
                if o is None or not repeated[i]:
                    result.rejected.append(det)
                    continue
                obs.append(o)
                crop_of.append(crops[i] if crops is not None else None)
            # a slaved camera that does not see the target (a tree or a roof in the way, fog, a few pixels)
            # must not count misses against the radar's tracks, or it kills them
            for tr, k in self._scan(t, obs, _never):
                obs[k] = dataclasses.replace(obs[k], track_id=tr.id)
                info = self._info_of(tr)
                info.confidences.append(obs[k].detection.confidence)
                if self.payload is not None and self.config.ground_payload and crop_of[k] is not None:
                    self._add_payload(info, crop_of[k])
            self._forget_dead()
            result.observations = obs
        result.tracks = self.trusted_tracks()
        result.best = self.best_track()
        return result

    def _add_payload(self, info: TrackInfo, crop: ImagePatch) -> None:
        p = float(self.payload.prob_loaded(crop))  # type: ignore[union-attr]
        info.payload_logodds = fuse_payload(info.payload_logodds, p, self.config.payload_forgetting)
        info.payload_n += 1

    def _forget_dead(self) -> None:
        alive = {tr.id for tr in self.tracks.tracks}
        for tid in [k for k in self._info if k not in alive]:
            del self._info[tid]

    # ---- beliefs -------------------------------------------------------------------------
    def track_confidence(self, track: Track) -> float:
        """Mean detector confidence of the track's last ``confidence_window`` camera detections, the observer's
        and the ground camera's (nan: none)."""
        info = self._info.get(track.id)
        if info is None or not info.confidences:
            return math.nan
        return float(np.mean(info.confidences))

    def trusted(self, track: Track) -> bool:
        """Confirmed by the tracker and either radar-supported or detected with enough confidence."""
        if not track.confirmed:
            return False
        if track.updates_by_source.get("radar", 0) >= self.config.cue_min_updates:
            return True
        conf = self.track_confidence(track)
        return math.isfinite(conf) and conf >= self.config.confirm_confidence

    def trusted_tracks(self) -> list[Track]:
        """The confirmed tracks that pass the confidence test, oldest first."""
        return [tr for tr in self.tracks.tracks if self.trusted(tr)]

    def designate(self, t: float, position: np.ndarray, velocity: np.ndarray | None = None) -> None:
        """Report the intruder at ``position`` (world) at ``t`` from now on, among several
        (:mod:`perception.pipeline.selection`); :meth:`reset` forgets it."""
        self._selector.designate(t, position, velocity)

    def best_track(self) -> Track | None:
        """The trusted track with the most updates, keeping the previous choice while it is trusted; after
        :meth:`designate`, the track nearest the designated intruder's expected position (gated), once it is
        trusted (:mod:`perception.pipeline.selection`)."""
        return self._selector.best(self.trusted_tracks(), self.tracks.tracks)

    def radar_cue(self) -> Track | None:
        """A tentative track with at least ``cue_min_updates`` radar updates (the most; after :meth:`designate`,
        the one nearest to the designated intruder when no unconfirmed track is nearer, gated), or None."""
        counts = {tr.id: tr.updates_by_source.get("radar", 0) for tr in self.tracks.tracks}
        cands = [tr for tr in self.tracks.tracks if counts[tr.id] >= self.config.cue_min_updates]
        return self._selector.cue(cands, counts, self.tracks.tracks)

    def payload_prob(self, track: Track) -> float:
        """P(loaded) of a track from its fused classifier outputs (0.5 without any)."""
        info = self._info.get(track.id)
        if info is None or info.payload_n == 0:
            return 0.5
        return payload_probability(info.payload_logodds)

    def estimate(self, t: float) -> TargetEstimate | None:
        """The best trusted track predicted to ``t``; without one, a radar cue; None when nothing is known."""
        track, confirmed = self.best_track(), True
        if track is None:
            track, confirmed = self.radar_cue(), False
            if track is None:
                return None
        self._selector.note(track, t)
        x, P = track.state_at(t)
        used = [s for s, n in track.updates_by_source.items() if n]
        source = "fused" if len(used) > 1 else (used[0] if used else "none")
        info = self._info.get(track.id)
        in_view = info is not None and info.last_camera is not None and info.last_camera_t == self._last_frame_t
        det = info.last_camera.detection if in_view and info.last_camera is not None else None
        return TargetEstimate(t, track.id, x[:3].copy(), x[3:].copy(), P, source, confirmed, in_view, det,
                              self.payload_prob(track), info.last_camera if info is not None else None,
                              self.own_error_cov(t) if track.updates_by_source.get("camera", 0) else None)


def _never(_position: np.ndarray) -> bool:
    """A coverage in which no track counts a miss."""
    return False


def _taken(track: Track, by_meas: dict[int, int]) -> int | None:
    """Index (in this scan) of the measurement ``track`` took, from its filter's measurement history."""
    hist = getattr(track.kf, "_hist", ())
    for m, _ in reversed(hist[-(len(by_meas) + 1):]):
        k = by_meas.get(id(m))
        if k is not None:
            return k
    return None
