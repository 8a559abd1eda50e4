"""The pipeline's plain data: :class:`NavSample` and :class:`GroundCameraReading` in;
:class:`CameraObservation`, :class:`TargetEstimate` and :class:`PerceptionResult` out."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from perception.tracking import PositionMeasurement, Track
from perception.types import Detection
from perception.validation import is_finite_number


@dataclass(frozen=True, eq=False)
class NavSample:
    """The observer's measured navigation at time ``t``: body position (world ENU, m) and attitude (rad)."""

    t: float
    position: np.ndarray
    roll: float
    pitch: float
    yaw: float

    def __post_init__(self) -> None:
        p = np.asarray(self.position, dtype=float).reshape(-1)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ValueError(f"NavSample.position: {self.position!r} is not allowed; expected 3 finite numbers (m)")
        for name in ("t", "roll", "pitch", "yaw"):
            v = getattr(self, name)
            if not is_finite_number(v):
                raise ValueError(f"NavSample.{name}: {v!r} is not allowed; expected a finite number")
        object.__setattr__(self, "position", p)

    @classmethod
    def from_reading(cls, reading: Any, t: float | None = None) -> NavSample:
        """From any object with ``position_world_estimate``, ``roll``, ``pitch``, ``yaw`` and ``t_stamp``."""
        try:
            return cls(float(reading.t_stamp if t is None else t), reading.position_world_estimate,
                       float(reading.roll), float(reading.pitch), float(reading.yaw))
        except AttributeError as err:
            raise ValueError(f"reading: {type(reading).__name__} is not allowed; expected a navigation reading "
                             f"with position_world_estimate, roll, pitch, yaw, t_stamp ({err})") from None


@dataclass(frozen=True, eq=False)
class GroundCameraReading:
    """A fixed pan-tilt camera's state at time ``t``: surveyed position (world ENU, m) and the encoders'
    pan (azimuth of the optical axis from east towards north) and tilt (elevation above horizontal), rad."""

    t: float
    position: np.ndarray
    pan: float
    tilt: float

    def __post_init__(self) -> None:
        p = np.asarray(self.position, dtype=float).reshape(-1)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ValueError(f"GroundCameraReading.position: {self.position!r} is not allowed; expected 3 finite "
                             "numbers (m)")
        for name in ("t", "pan", "tilt"):
            v = getattr(self, name)
            if not is_finite_number(v):
                raise ValueError(f"GroundCameraReading.{name}: {v!r} is not allowed; expected a finite number")
        if abs(self.tilt) > 0.5 * np.pi:
            raise ValueError(f"GroundCameraReading.tilt: {self.tilt!r} is not allowed; expected -pi/2 .. pi/2 (rad)")
        object.__setattr__(self, "position", p)


@dataclass(frozen=True, eq=False)
class CameraObservation:
    """One detection converted to a measurement: camera-frame (range, az, el) and covariance as used, the
    world :class:`PositionMeasurement`, the id of the track it updated (None: none), the range scale
    applied by the online calibration (1: none; the estimator's own range is ``rae[0] / range_scale``),
    and the measured camera position and unit line of sight (world)."""

    detection: Detection
    rae: np.ndarray
    cov_rae: np.ndarray
    measurement: PositionMeasurement
    track_id: int | None = None
    range_scale: float = 1.0
    camera_position: np.ndarray | None = None
    direction: np.ndarray | None = None

    @property
    def uncalibrated_position(self) -> np.ndarray:
        """World position from the distance estimator's own range (no calibration)."""
        assert self.camera_position is not None and self.direction is not None
        return self.camera_position + self.direction * (float(self.rae[0]) / self.range_scale)


@dataclass(frozen=True, eq=False)
class TargetEstimate:
    """The belief about one target at time ``t``: world position/velocity, 6x6 covariance, and where it came from.

    ``confirmed`` is False for a radar cue (a tentative radar track); ``in_view`` says a detection
    was associated with the track in the latest camera frame (``detection``); ``last_camera`` is
    the latest camera measurement of the track (any frame).

    ``covariance`` is the track filter's. For a track the camera fed it is right for the target's position
    *relative to the observer's own estimate*, the quantity the camera measures; ``own_position_cov`` is then
    the observer's own-position error (3x3; :meth:`OwnPosition.common_cov`), which every camera measurement
    shares and the filter therefore averages down as if it were fresh noise, and :attr:`world_covariance`
    adds it back for the target's world position. A track no own-camera measurement fed (the radar's, a
    ground camera's, a teammate's) carries none: its measurements are not placed through the own estimate.
    """

    t: float
    track_id: int
    position: np.ndarray
    velocity: np.ndarray
    covariance: np.ndarray
    source: str
    confirmed: bool
    in_view: bool
    detection: Detection | None
    payload_prob: float
    last_camera: CameraObservation | None
    own_position_cov: np.ndarray | None = None

    @property
    def world_covariance(self) -> np.ndarray:
        """The 6x6 covariance of the world position and velocity: ``covariance`` with ``own_position_cov``
        added to its position block (an overstatement where a radar, whose measurements do not carry the
        observer's error, shares the track with the camera: the share of each is not modelled)."""
        if self.own_position_cov is None:
            return self.covariance
        P = self.covariance.copy()
        P[:3, :3] += self.own_position_cov
        return P


@dataclass(eq=False)
class PerceptionResult:
    """What one :meth:`Perception.update` produced: converted detections, dropped ones, trusted tracks."""

    t: float
    observations: list[CameraObservation] = field(default_factory=list)
    rejected: list[Detection] = field(default_factory=list)
    tracks: list[Track] = field(default_factory=list)
    best: Track | None = None
