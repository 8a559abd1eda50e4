"""Settings of the tracker's filters (:class:`KalmanConfig`), shared by the constant-velocity filter
(:mod:`perception.tracking.kalman`), the IMM (:mod:`perception.tracking.imm`) and the track manager."""

from __future__ import annotations

from dataclasses import dataclass

from perception.tracking.gating import chi2_3
from perception.validation import Config, ConfigError, option


@dataclass(frozen=True)
class KalmanConfig(Config):
    """Constant-velocity filter settings (SI units)."""

    accel_std: float = option(
        2.0, gt=0, doc="σ of the white-noise acceleration per axis (m/s²), Q's variance"
    )
    init_speed_std: float = option(10.0, gt=0, doc="σ of each velocity component of a new track (m/s)")
    gate_probability: float = option(0.999, gt=0, lt=1, doc="χ²(3) probability inside the Mahalanobis gate")
    max_speed: float = option(40.0, gt=0, doc="largest possible target speed (m/s)")
    max_accel: float = option(30.0, gt=0, doc="largest possible target acceleration (m/s²)")
    physical_sigmas: float = option(4.0, gt=0, doc="noise allowance (in σ) of the speed/accel checks")
    clamp_speed: bool = option(True, doc="clamp the estimated speed to max_speed after each update")
    history_length: int = option(64, ge=1, doc="measurements kept for re-processing late ones")
    hot_path: str = option("lean", choices=("lean", "filterpy"), doc="numpy algebra or filterpy's generic KF")
    motion: str = option("cv", choices=("cv", "imm"),
                         doc="constant velocity, or the IMM of constant velocity + hover (perception.tracking.imm)")
    hover_position_std: float = option(0.1, gt=0, doc="IMM hover model: position random walk σ (m/√s)")
    hover_speed_std: float = option(0.2, gt=0, doc="IMM hover model: σ of each velocity component (m/s)")
    hover_accel_std: float | None = option(None, gt=0, doc="IMM: None = the hover model above; a value = a quiet "
                                                           "constant-velocity model with this acceleration σ (m/s²)")
    mean_move_s: float = option(10.0, gt=0, doc="IMM: mean time the target keeps moving before it hovers (s)")
    mean_hover_s: float = option(10.0, gt=0, doc="IMM: mean time the target hovers before it moves (s)")
    initial_hover_probability: float = option(0.5, gt=0, lt=1, doc="IMM: hover probability of a new track")
    correlation_time_s: float | None = option(None, gt=0, doc="time constant (s) of the camera measurements' "
                                              "correlated error (a Schmidt consider state); None: taken as white")
    min_mode_probability: float = option(0.1, gt=0, lt=0.5, doc="IMM: floor of each mode's probability; keeps "
                                         "the constant-velocity model in the mixture so that, after a hover, "
                                         "radar ranges of a target flying off along the line of sight still gate in")

    PRESETS = {
        "default": {},
        "agile": {"accel_std": 6.0, "max_accel": 60.0, "max_speed": 60.0},
        "smooth": {"accel_std": 0.7},
        "imm": {"motion": "imm"},
    }

    def validate(self) -> None:
        if self.motion == "imm" and self.hot_path == "filterpy":
            raise ConfigError("hot_path", "'filterpy' is not allowed with motion='imm'; the IMM runs numpy "
                                          "algebra (checked against filterpy's IMMEstimator in the tests)")
        if self.correlation_time_s is not None and self.hot_path == "filterpy":
            raise ConfigError("hot_path", "'filterpy' is not allowed with correlation_time_s set; filterpy's "
                                          "KalmanFilter has no consider state")

    @property
    def gate_threshold(self) -> float:
        """The χ²(3) gate on d²."""
        return chi2_3(self.gate_probability)
