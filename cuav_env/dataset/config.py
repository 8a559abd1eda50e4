"""What a dataset contains: the conditions to draw from and how images are written."""

from __future__ import annotations

from dataclasses import dataclass

from cuav_env.camera_config import CameraConfig
from cuav_env.config import NAMED_COLORS, PAYLOAD_KINDS, WEATHERS, WORLDS, choice_list
from cuav_env.drones.catalog import TARGET_MODELS
from perception.validation import Config, ConfigError, option

VIEWS = ("above", "level", "below")
VIEW_ELEVATION_DEG = {"above": (-50.0, -10.0), "level": (-10.0, 10.0), "below": (10.0, 50.0)}
"""Line-of-sight elevation from the observer to the target for each view class."""
WORLD_NAMES = WORLDS


@dataclass(frozen=True)
class DatasetConfig(Config):
    """Conditions are drawn per *sequence* (a short clip of consecutive frames), with the
    drone type and loaded/unloaded stratified so the classes are balanced exactly."""

    frames: int = option(1000, ge=1, le=10_000_000, doc="number of sequences x sequence_length to aim for")
    sequence_length: int = option(8, ge=1, le=300, doc="consecutive frames (30 fps) per sequence")
    seed: int = option(0, ge=0, doc="every sequence is drawn from (seed, sequence index)")
    models: tuple[str, ...] = option(TARGET_MODELS, convert=choice_list(TARGET_MODELS))
    payloads: tuple[str, ...] = option(PAYLOAD_KINDS, convert=choice_list(PAYLOAD_KINDS),
                                       doc="payload kinds; loaded and unloaded are balanced")
    colors: tuple[str, ...] = option(("black", "orange", "grey"), convert=choice_list(tuple(NAMED_COLORS)),
                                     doc="payload colours")
    worlds: tuple[str, ...] = option(WORLD_NAMES, convert=choice_list(WORLD_NAMES))
    weathers: tuple[str, ...] = option(("sunny", "rainy", "snowy", "foggy"), convert=choice_list(WEATHERS))
    distance_m: tuple[float, float] = option((5.0, 120.0), gt=0.5, le=2000.0, doc="camera-to-target range")
    views: tuple[str, ...] = option(VIEWS, convert=choice_list(VIEWS))
    border_p: float = option(0.0, ge=0.0, le=1.0, doc="chance of planning a sequence's target on an image edge, "
                             "partly cut by it (more truncated boxes to learn from; 0 keeps a seed's sets as before)")
    camera: CameraConfig = option(default_factory=CameraConfig, doc="the observer's camera (preset sim/flight)")
    mounts: tuple[str, ...] = option(("gimbal", "fixed"), convert=choice_list(("gimbal", "fixed")),
                                     doc="fixed: the camera follows the observer's attitude")
    observer_tilt_deg: float = option(15.0, ge=0.0, le=45.0, doc="max observer roll/pitch (fixed mount)")
    sensor: str = option("default", choices=("ideal", "default", "poor"), doc="camera sensor effects")
    crop_margin: float = option(0.5, ge=0.0, le=5.0, doc="crop side = box side x (1 + 2 margin)")
    min_crop_px: int = option(32, ge=8, le=1024, doc="smallest saved crop side (px, full resolution)")
    full_frames: bool = option(False, doc="also write the full frame of every sample (JPEG)")
    full_frame_width: int | None = option(None, ge=64, le=8192, doc="resize full frames to this width")

    def validate(self) -> None:
        lo, hi = self.distance_m
        if lo >= hi:
            raise ConfigError("distance_m", f"{self.distance_m!r} must be (min, max) with min < max")

    @property
    def sequences(self) -> int:
        """Sequences to generate: enough for ``frames``, rounded up to whole blocks of
        (drone type x loaded/unloaded) so the classes are exactly balanced."""
        n = -(-self.frames // self.sequence_length)
        block = 2 * len(self.models) if ("none" in self.payloads and len(self.payloads) > 1) else len(self.models)
        return -(-n // block) * block
