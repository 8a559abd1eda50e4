"""Scripted chase policies: map the env's observation vector to an action.

They read the observation by field name (``cuav_env.envs.spaces.OBS_INDEX``), so they work
unchanged whether the target part comes from the truth (oracle) or from the tracker.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from cuav_env.envs.spaces import OBS_FIELDS, OBS_INDEX
from perception.validation import ConfigError, check_number

_SCALE = {name: scale for name, _, scale in OBS_FIELDS}


def _get(obs: np.ndarray, name: str) -> float:
    return float(obs[OBS_INDEX[name]]) * _SCALE[name]


def _clip(x: float) -> float:
    return max(-1.0, min(1.0, x))


def _turn_to(bearing: float, obs: np.ndarray, yaw_gain: float, max_yaw_rate: float) -> float:
    """The yaw action that turns to ``bearing`` (rad, left positive). Within 30° of dead astern a noisy
    bearing flips between +π and −π from step to step, and a command that followed it would chatter
    left-right and never turn round; there the turn keeps the previous action's direction."""
    prev = _get(obs, "prev_action_yaw")
    if abs(bearing) > math.radians(150.0) and prev != 0.0 and (bearing > 0) != (prev > 0):
        bearing -= math.copysign(2.0 * math.pi, bearing)  # the same way round as before, a little farther
    return _clip(yaw_gain * bearing / max_yaw_rate)


def standoff_for(band: tuple[float, float]) -> float:
    """The range :class:`PurePursuit` holds for a reward stand-off band: 2.5 m nearer than its middle
    (the range estimate's spread keeps it inside the band on both sides)."""
    return (band[0] + band[1]) / 2.0 - 2.5


@dataclass(frozen=True)
class ObserverLimits:
    """The observer's limits the action is normalised by (:class:`PurePursuit` carries the same fields)."""

    max_speed: float = 22.0
    max_climb: float = 8.0
    max_descent: float = 5.0
    max_yaw_rate: float = math.radians(180.0)

    def __post_init__(self) -> None:
        for name in ("max_speed", "max_climb", "max_descent", "max_yaw_rate"):
            check_number(name, getattr(self, name), gt=0.0)


def _heading_action(vx: float, vy: float, vz: float, yaw: float, p: ObserverLimits | PurePursuit) -> np.ndarray:
    """A velocity set-point (heading frame, m/s) and a yaw action (-1..1) as the normalised action,
    with ``p``'s limits (an :class:`ObserverLimits`, or a :class:`PurePursuit`, which has the same four)."""
    return np.array([
        _clip(vx / p.max_speed), _clip(vy / p.max_speed),
        _clip(vz / (p.max_climb if vz >= 0 else p.max_descent)), _clip(yaw),
    ], dtype=np.float32)


@dataclass
class HoverAndWatch:
    """Hold position and keep the target centred by turning (yaw) only."""

    yaw_gain: float = 1.5
    max_yaw_rate: float = math.radians(180.0)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        bearing = math.atan2(_get(obs, "target_pos_left"), _get(obs, "target_pos_fwd"))
        yaw = _turn_to(bearing, obs, self.yaw_gain, self.max_yaw_rate) if _get(obs, "target_has_track") > 0.5 else 0.0
        return np.array([0.0, 0.0, 0.0, yaw], dtype=np.float32)


@dataclass
class PurePursuit:
    """Fly toward the target and hold ``standoff`` m behind it on the line of sight.

    Velocity command = target velocity (feed-forward) + ``gain`` x range error along the
    line of sight; altitude matched to the target plus ``height_offset``; yaw keeps the
    target on the optical axis. Normalisation constants are the observer's limits.
    """

    standoff: float = 25.0
    gain: float = 0.6
    height_offset: float = 0.0
    yaw_gain: float = 2.0
    max_speed: float = 22.0
    max_climb: float = 8.0
    max_descent: float = 5.0
    max_yaw_rate: float = math.radians(180.0)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        if _get(obs, "target_has_track") < 0.5:  # nothing known: hover and turn slowly to search
            return np.array([0.0, 0.0, 0.0, 0.3], dtype=np.float32)
        fwd, left, up = _get(obs, "target_pos_fwd"), _get(obs, "target_pos_left"), _get(obs, "target_pos_up")
        tv = (_get(obs, "target_vel_fwd") + _get(obs, "own_vel_fwd"),
              _get(obs, "target_vel_left") + _get(obs, "own_vel_left"),
              _get(obs, "target_vel_up") + _get(obs, "own_vel_up"))
        horiz = math.hypot(fwd, left)
        ux, uy = (fwd / horiz, left / horiz) if horiz > 1e-6 else (1.0, 0.0)
        err = horiz - self.standoff
        vx = tv[0] + self.gain * err * ux
        vy = tv[1] + self.gain * err * uy
        vz = tv[2] + self.gain * (up - self.height_offset)
        return _heading_action(vx, vy, vz, _turn_to(math.atan2(left, fwd), obs, self.yaw_gain, self.max_yaw_rate),
                               self)


@dataclass
class ProportionalNavigation:
    """Proportional navigation in the horizontal plane, with a stand-off along the line of sight.

    Across the line of sight the command is true PN: the observer accelerates at
    ``nav_gain`` x closing speed x line-of-sight rate (the rate from the estimated relative position
    and velocity), applied to its own velocity over ``response_s`` (about the velocity loop's time
    constant), so it leads a crossing target onto a collision course instead of chasing its tail.
    The closing speed in that product is at least ``min_closing`` m/s, so the law keeps nulling the
    line-of-sight rate while it holds the stand-off. Along the line of sight the observer moves
    with the target plus ``gain`` x (range - ``standoff``), with what is left of the speed limit after
    the lead (the horizontal vector is limited as a whole, so a saturated approach keeps its direction
    and its lead); altitude and yaw as :class:`PurePursuit`.
    Without a track it hovers and turns slowly, like :class:`PurePursuit`.
    """

    standoff: float = 25.0
    nav_gain: float = 3.0
    min_closing: float = 3.0
    response_s: float = 0.5
    gain: float = 0.6
    height_offset: float = 0.0
    yaw_gain: float = 2.0
    limits: ObserverLimits = field(default_factory=ObserverLimits)

    def __post_init__(self) -> None:
        for name in ("standoff", "nav_gain", "response_s", "gain", "yaw_gain"):
            check_number(name, getattr(self, name), gt=0.0)
        check_number("min_closing", self.min_closing, ge=0.0)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        if _get(obs, "target_has_track") < 0.5:
            return np.array([0.0, 0.0, 0.0, 0.3], dtype=np.float32)
        rx, ry, up = _get(obs, "target_pos_fwd"), _get(obs, "target_pos_left"), _get(obs, "target_pos_up")
        vrx, vry, vrz = _get(obs, "target_vel_fwd"), _get(obs, "target_vel_left"), _get(obs, "target_vel_up")
        ox, oy, oz = _get(obs, "own_vel_fwd"), _get(obs, "own_vel_left"), _get(obs, "own_vel_up")
        rng = math.hypot(rx, ry)
        if rng < 1e-6:
            return _heading_action(vrx + ox, vry + oy, vrz + oz + self.gain * (up - self.height_offset), 0.0,
                                   self.limits)  # right overhead: no line of sight to steer by
        ux, uy = rx / rng, ry / rng  # along the line of sight
        nx, ny = -uy, ux  # across it, to the left
        los_rate = (rx * vry - ry * vrx) / rng**2  # rad/s, positive when the sight line turns left
        closing = -(rx * vrx + ry * vry) / rng
        accel = self.nav_gain * max(closing, self.min_closing) * los_rate  # m/s², along (nx, ny)
        vmax = self.limits.max_speed
        across = max(-vmax, min(vmax, (ox * nx + oy * ny) + self.response_s * accel))
        along = ((vrx + ox) * ux + (vry + oy) * uy) + self.gain * (rng - self.standoff)
        room = math.sqrt(vmax * vmax - across * across)  # the speed limit on the whole horizontal vector,
        along = max(-room, min(room, along))  # the lead across the sight line kept first
        vz = vrz + oz + self.gain * (up - self.height_offset)
        return _heading_action(along * ux + across * nx, along * uy + across * ny, vz,
                               _turn_to(math.atan2(ry, rx), obs, self.yaw_gain, self.limits.max_yaw_rate), self.limits)


@dataclass
class RadarCuedSearch:
    """Chase while there is a track; without one, go where the target was last known and look there.

    While the observation has a track (a confirmed camera track, or a radar cue: a tentative radar
    track the env hands over before the camera sees anything), ``chase`` flies it (a cue is flown to
    like a track, the camera turned to its bearing). When the track is gone, the policy flies to
    the last estimate it saw, moved on by that estimate's velocity for up to ``extrapolate_s``, at
    the target's last altitude, the camera turned towards it; within ``search_radius`` of it, it
    holds there and turns at ``scan_rate`` to sweep the camera round. After ``give_up_s`` with no
    track, or when nothing was ever known, it hovers and scans.

    It remembers that point in a frame it dead-reckons from the observation's own velocity and
    yaw rate over ``dt`` per call (the env's control period), so it holds state: call
    :meth:`reset` at the start of every episode (:func:`policies.evaluate.run_episode` does).
    """

    chase: PurePursuit | ProportionalNavigation = field(default_factory=PurePursuit)
    dt: float = 1.0 / 30.0
    extrapolate_s: float = 3.0
    search_radius: float = 10.0
    scan_rate: float = math.radians(60.0)
    give_up_s: float = 30.0
    approach_speed: float = 15.0

    def __post_init__(self) -> None:
        if not isinstance(self.chase, (PurePursuit, ProportionalNavigation)):
            raise ConfigError("chase", f"{type(self.chase).__name__} is not allowed; give a PurePursuit or a "
                              "ProportionalNavigation")
        for name in ("dt", "search_radius", "scan_rate", "give_up_s", "approach_speed"):
            check_number(name, getattr(self, name), gt=0.0)
        check_number("extrapolate_s", self.extrapolate_s, ge=0.0)
        self.reset()

    def reset(self) -> None:
        """Forget the last episode: own position and heading back to zero, no remembered target."""
        self._pos = np.zeros(2)  # own horizontal position in the dead-reckoned frame (m)
        self._yaw = 0.0  # own heading in that frame (rad)
        self._target: np.ndarray | None = None  # last known target position (x, y) in that frame
        self._target_vel = np.zeros(2)
        self._z = 0.0  # own height in that frame (m), from the own vertical velocity
        self._target_z = 0.0  # last known target height in that frame (m)
        self._lost_s = 0.0

    def _to_frame(self, fwd: float, left: float) -> np.ndarray:
        c, s = math.cos(self._yaw), math.sin(self._yaw)
        return np.array([c * fwd - s * left, s * fwd + c * left])

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        own = self._to_frame(_get(obs, "own_vel_fwd"), _get(obs, "own_vel_left"))
        self._pos = self._pos + own * self.dt
        self._yaw += _get(obs, "own_yaw_rate") * self.dt
        self._z += _get(obs, "own_vel_up") * self.dt  # not the altitude above ground: the ground varies
        if _get(obs, "target_has_track") > 0.5:
            self._target = self._pos + self._to_frame(_get(obs, "target_pos_fwd"), _get(obs, "target_pos_left"))
            self._target_vel = own + self._to_frame(_get(obs, "target_vel_fwd"), _get(obs, "target_vel_left"))
            self._target_z = self._z + _get(obs, "target_pos_up")
            self._lost_s = 0.0
            return self.chase(obs)
        self._lost_s += self.dt
        limits = self.chase if isinstance(self.chase, PurePursuit) else self.chase.limits
        if self._target is None or self._lost_s > self.give_up_s:
            return _heading_action(0.0, 0.0, 0.0, self.scan_rate / limits.max_yaw_rate, limits)
        goal = self._target + self._target_vel * min(self._lost_s, self.extrapolate_s)
        dx, dy = goal - self._pos
        c, s = math.cos(self._yaw), math.sin(self._yaw)
        fwd, left = c * dx + s * dy, -s * dx + c * dy  # the goal in the heading frame
        dist = math.hypot(fwd, left)
        vz = self.chase.gain * (self._target_z - self._z)
        if dist <= self.search_radius:
            return _heading_action(0.0, 0.0, vz, self.scan_rate / limits.max_yaw_rate, limits)
        speed = min(self.approach_speed, self.chase.gain * dist)
        return _heading_action(speed * fwd / dist, speed * left / dist, vz,
                               _turn_to(math.atan2(left, fwd), obs, self.chase.yaw_gain, limits.max_yaw_rate), limits)
