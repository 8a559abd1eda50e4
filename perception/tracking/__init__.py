"""Tracking: constant-velocity Kalman filter (filterpy) or a CV + hover IMM, gating, fusion of camera and radar
position measurements, multi-target track management and a moving-average baseline."""

from perception.tracking.imm import IMMKF, make_filter
from perception.tracking.kalman import ConstantVelocityKF, UpdateResult, process_noise
from perception.tracking.kalman_config import KalmanConfig
from perception.tracking.measurements import PositionMeasurement, camera_measurement, radar_measurement
from perception.tracking.smoothing import MovingAverage, moving_average
from perception.tracking.track_manager import Track, TrackManager, TrackManagerConfig

__all__ = [
    "ConstantVelocityKF",
    "IMMKF",
    "make_filter",
    "KalmanConfig",
    "UpdateResult",
    "process_noise",
    "PositionMeasurement",
    "camera_measurement",
    "radar_measurement",
    "MovingAverage",
    "moving_average",
    "Track",
    "TrackManager",
    "TrackManagerConfig",
]
