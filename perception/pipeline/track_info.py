"""What the pipeline remembers about each track besides the tracker's state: recent detector
confidences, the payload log-odds, the latest camera and radar updates, the range calibration."""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

from perception.pipeline.records import CameraObservation


@dataclass(eq=False)
class TrackInfo:
    """Per-track bookkeeping of :class:`~perception.pipeline.Perception` (keyed by track id)."""

    confidences: deque
    payload_logodds: float = 0.0
    payload_n: int = 0
    last_camera: CameraObservation | None = None
    last_camera_t: float = -math.inf
    last_radar_t: float = -math.inf
    log_scale: float = 0.0  # log(true range / estimator range), learnt from radar-ranged frames
    scale_n: int = 0
