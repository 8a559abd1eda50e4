"""Configuration of a team: one observer per target in one airspace (SPEC §6's S1, S3 and S4).

Every observer carries the same sensors and perception (``env``, an :class:`~cuav_env.config.EnvConfig`);
observer ``i`` is sent after ``targets[i]`` and sees the other targets, and ``env.other_targets``, as
other intruders. The ground radar and ``env.ground_camera`` (SPEC §6: one radar, one PTZ camera) are one
each, read by every observer's pipeline; the camera's head follows pair ``ground_camera_follows`` (or the
pair that needs it most, ``'least_seen'``).
"""

from __future__ import annotations

import dataclasses
import numbers
from dataclasses import dataclass
from typing import Any

from cuav_env.config import MAX_OTHER_TARGETS, EnvConfig, TargetConfig, to_other_targets
from perception.validation import Config, ConfigError, option

MAX_PAIRS = 5
"""SPEC §6's S4: five observer/target pairs."""


def to_team_targets(field: str, value: Any) -> tuple[TargetConfig, ...]:
    """The team's targets: a list of drone type names, mappings of TargetConfig fields or TargetConfigs."""
    if isinstance(value, list | tuple) and not 1 <= len(value) <= MAX_PAIRS:
        raise ConfigError(field, f"{len(value)} targets are not allowed; give 1 to {MAX_PAIRS} (one observer each)")
    return to_other_targets(field, value)


LEAST_SEEN = "least_seen"


@dataclass(frozen=True)
class DatalinkConfig(Config):
    """The link the observers share their camera measurements over (``TeamConfig.share_detections``).

    Each frame's measurements from one observer to another are one message: lost with
    ``loss_probability`` (a stream of the episode's own), not delivered when the two
    are farther apart than ``max_range_m`` when it is sent, and otherwise fused ``latency_steps`` control steps
    after the frame (1: the receiver's next estimate uses it; later ones are fused at their own time stamp,
    the filters re-processing what came after). The default is the ideal link of one step.

    Losses are independent from message to message unless ``burst_length_steps`` is given: then each
    (sender, receiver) pair's link is a two-state Markov chain (Gilbert–Elliott, every message sent in the
    bad state lost, none in the good one) whose bad state lasts that many steps on average and holds
    ``loss_probability`` of the time, so losses come in fades. Independent losses are the chain whose mean
    run of losses is 1 / (1 − loss_probability) steps, the shortest allowed."""

    # at most 2 s: a filter keeps 64 measurements of its track for re-processing late ones (about 2 s of the
    # receiver's own frames alone); older ones are rejected as too_old, so a longer latency would fuse nothing
    latency_steps: int = option(1, ge=1, le=60, doc="control steps from a frame to its arrival (1: the next "
                                                    "step's estimate uses it; at most 60)")
    loss_probability: float = option(0.0, ge=0.0, lt=1.0, doc="each message (one frame, one sender to one "
                                                              "receiver) is lost with this probability")
    max_range_m: float | None = option(None, gt=0.0, doc="messages between observers farther apart than this "
                                                         "(m) are not delivered; None: any distance")
    burst_length_steps: float | None = option(None, ge=1.0, le=1e6,
                                              doc="mean run of lost messages (control steps) on a pair's link, "
                                                  "losses in fades; None: each message lost independently")

    PRESETS = {"ideal": {}, "degraded": {"latency_steps": 6, "loss_probability": 0.2, "max_range_m": 300.0},
               "fading": {"latency_steps": 6, "loss_probability": 0.2, "max_range_m": 300.0,
                          "burst_length_steps": 15.0}}

    def validate(self) -> None:
        if self.burst_length_steps is None:
            return
        if self.loss_probability == 0.0:
            raise ConfigError("burst_length_steps", f"{self.burst_length_steps!r} is not allowed with "
                                                    "loss_probability 0; a link that loses nothing has no fades")
        shortest = 1.0 / (1.0 - self.loss_probability)
        if self.burst_length_steps < shortest * (1.0 - 1e-12):
            raise ConfigError("burst_length_steps", f"{self.burst_length_steps!r} is not allowed with loss_probability "
                                                    f"{self.loss_probability!r}; give at least {shortest:.6g} (the "
                                                    "mean run of independent losses) or None")

    def fade_correlation(self) -> float | None:
        """λ = 1 − 1 / (L·(1 − p)) of the Gilbert–Elliott chain (L ``burst_length_steps``, p ``loss_probability``):
        P(lost | the step before lost) − P(lost | the step before delivered), 0 for independent losses; None without
        fades. The chain loses a message after a loss with probability p + (1 − p)·λ, after a delivery p·(1 − λ)."""
        if self.burst_length_steps is None:
            return None
        return max(0.0, 1.0 - 1.0 / (self.burst_length_steps * (1.0 - self.loss_probability)))

    def fade_transitions(self) -> tuple[float, float] | None:
        """(P(good → bad), P(bad → good)) per step of the Gilbert–Elliott chain, or None for independent losses."""
        lam = self.fade_correlation()
        if lam is None:
            return None
        return self.loss_probability * (1.0 - lam), (1.0 - self.loss_probability) * (1.0 - lam)

    @property
    def is_ideal(self) -> bool:
        """Whether this is the default link (one step, no loss, any range)."""
        return self == DatalinkConfig()


def to_follows(field: str, value: Any) -> int | str:
    """A pair index (0 to ``MAX_PAIRS - 1``) or ``'least_seen'``."""
    if value == LEAST_SEEN:
        return value
    if isinstance(value, numbers.Integral) and not isinstance(value, bool) and 0 <= value < MAX_PAIRS:
        return int(value)
    raise ConfigError(field, f"{value!r} is not allowed; give a pair index 0 to {MAX_PAIRS - 1} or '{LEAST_SEEN}'")


@dataclass(frozen=True)
class TeamConfig(Config):
    """Observer/target pairs flying at once in one world."""

    targets: tuple[TargetConfig, ...] = option(("phantom", "phantom"), convert=to_team_targets,
                                               doc="one observer is sent after each (drone type names or mappings "
                                                   f"of TargetConfig fields; 1 to {MAX_PAIRS})")
    env: EnvConfig = option(default_factory=EnvConfig,
                            doc="every observer's sensors, perception, world, weather, scenario and reward "
                                "(its target is replaced by targets[i])")
    spacing_m: float = option(40.0, ge=0.0, le=500.0,
                              doc="the observers start at least this far apart (redrawn up to 50 times)")
    spread_m: float = option(100.0, gt=0.0, le=1000.0,
                             doc="observers after the first start within this radius of the first's start")
    max_steps: int = option(1800, ge=1, le=10**7, doc="steps before every observer is truncated")
    ground_camera_follows: int | str = option(0, convert=to_follows,
                                              doc="with env.ground_camera: the pair whose observer's belief the one "
                                                  "ground camera's head follows (every observer's pipeline reads "
                                                  "its frames; once that observer is done, as 'least_seen'), or "
                                                  "'least_seen': it stays on a pair while that pair's observer "
                                                  "lacks its target in its own view, then moves to the pair that "
                                                  "has lacked it longest")

    share_detections: bool = option(False, doc="each observer's pipeline also fuses the other observers' camera "
                                               "measurements (world frame, over ``datalink``; they add evidence "
                                               "only: no misses, no new tracks)")
    datalink: DatalinkConfig = option(default_factory=DatalinkConfig,
                                      doc="with share_detections: the link's latency, loss and range (a preset "
                                          "'ideal' (default: one step, no loss) or 'degraded', or a mapping of "
                                          "DatalinkConfig fields)")

    def validate(self) -> None:
        env = self.env
        if self.share_detections and env.perception == "oracle":
            raise ConfigError("share_detections", "True is not allowed with env.perception 'oracle', which has no "
                                                  "camera measurements; choose classical, learned or surrogate")
        if not self.datalink.is_ideal and not self.share_detections:
            raise ConfigError("datalink", "is not allowed without share_detections: nothing is sent over it")
        if env.target != TargetConfig():
            raise ConfigError("env.target", "is not allowed in a team: each observer's target is one of targets")
        follows = self.ground_camera_follows
        if follows != LEAST_SEEN and follows >= len(self.targets):
            raise ConfigError("ground_camera_follows", f"{follows!r} is not allowed with {len(self.targets)} "
                              f"targets; give a pair index 0 to {len(self.targets) - 1} or '{LEAST_SEEN}'")
        if self.ground_camera_follows and env.ground_camera is None:
            raise ConfigError("ground_camera_follows", f"{self.ground_camera_follows!r} is not allowed without "
                              "env.ground_camera; give a ground camera or leave it 0")
        total = len(self.targets) - 1 + len(env.other_targets)
        if total > MAX_OTHER_TARGETS:
            raise ConfigError("env.other_targets", f"{len(env.other_targets)} intruders beside {len(self.targets)} "
                              f"targets are not allowed; at most {MAX_OTHER_TARGETS + 1} drones besides the observers")
        if self.spread_m < self.spacing_m and len(self.targets) > 1:
            raise ConfigError("spread_m", f"{self.spread_m!r} is not allowed below spacing_m {self.spacing_m!r}")
        try:
            self.world_config()  # one file curve per drone, checked by EnvConfig
        except ConfigError as err:
            if not err.field.startswith("other_targets["):
                raise err.under("env") from None
            k = int(err.field.removeprefix("other_targets[").split("]")[0])  # world_config's intruder index
            name = f"targets[{k + 1}]" if k + 1 < self.pairs else f"env.other_targets[{k + 1 - self.pairs}]"
            raise ConfigError(f"{name}{err.field.split(']', 1)[1]}", err.detail.replace(
                "the target or an earlier intruder", "another target or intruder")) from None

    @property
    def pairs(self) -> int:
        """Number of observer/target pairs."""
        return len(self.targets)

    def world_config(self) -> EnvConfig:
        """The env config the world is built from: target 0 as the target, the others and ``env.other_targets``
        as intruders."""
        return self.observer_config(0)

    def observer_config(self, i: int) -> EnvConfig:
        """Observer ``i``'s view of the airspace: ``targets[i]`` is its target, every other drone an intruder
        (the other targets in order, then ``env.other_targets``)."""
        others = self.targets[:i] + self.targets[i + 1:] + self.env.other_targets
        return dataclasses.replace(self.env, target=self.targets[i], other_targets=others)
