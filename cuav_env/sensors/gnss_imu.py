"""Observer navigation sensors: GNSS (lat/lon/alt) and attitude (IMU/AHRS) with noise, bias, rate, latency.

The perception pipeline only ever sees these readings, never the truth.

* **GNSS**: the true world position plus a bias plus white noise (σ per horizontal axis, east
  and north, and σ vertical), reported as WGS-84 lat/lon/alt around the world origin (through
  :mod:`perception.geometry`, pymap3d). Bias models: ``none``; ``random_walk`` (b += N(0,
  walk²·dt) per sample, starting from N(0, bias_std²)); ``gauss_markov`` (first order, time
  constant τ, steady-state σ = bias_std).
* **Attitude**: true roll/pitch/yaw plus white noise, plus a constant per-episode bias (yaw
  σ ``yaw_bias_std_deg``, roll/pitch σ ``roll_pitch_bias_std_deg``) drawn at :meth:`reset`.

Timing: each stream samples at its own rate (at the first :meth:`NavigationSensors.update`
call at or after each k/rate, using the truth of that call: sample-and-hold, so the effective
rate is at most the call rate). A reading describes its stamp ``t`` and becomes available at
``t + latency``, except the very first reading of each stream in an episode, which is
available at once (the sensors were running before the episode began).
"""

from __future__ import annotations

import bisect
import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from perception.geometry import (
    GeodeticOrigin,
    enu_to_geodetic,
    euler_to_quat,
    quat_to_euler,
    slerp,
    wrap_angle,
)
from perception.validation import Config, option


@dataclass(frozen=True)
class GnssConfig(Config):
    """GNSS receiver: rate, latency, white noise and bias (m, s)."""

    rate_hz: float = option(5.0, gt=0, doc="fix rate (Hz)")
    latency_s: float = option(0.02, ge=0, doc="delay until a fix is available (s)")
    horizontal_std: float = option(1.5, ge=0, doc="white-noise σ per horizontal axis, east and north (m)")
    vertical_std: float = option(3.0, ge=0, doc="white-noise σ of the altitude (m)")
    bias_model: str = option("random_walk", choices=("none", "random_walk", "gauss_markov"), doc="bias model")
    bias_walk_horizontal: float = option(0.05, ge=0, doc="random-walk σ per horizontal axis (m/√s)")
    bias_walk_vertical: float = option(0.1, ge=0, doc="random-walk σ of the altitude (m/√s)")
    bias_std_horizontal: float = option(
        0.0, ge=0, doc="initial (random_walk) / steady-state (gauss_markov) σ (m)"
    )
    bias_std_vertical: float = option(0.0, ge=0, doc="same for the altitude (m)")
    bias_time_constant_s: float = option(60.0, gt=0, doc="gauss_markov correlation time (s)")


@dataclass(frozen=True)
class AttitudeConfig(Config):
    """IMU/AHRS attitude output: rate, latency, white noise and constant per-episode biases (deg)."""

    rate_hz: float = option(50.0, gt=0, doc="output rate (Hz)")
    latency_s: float = option(0.02, ge=0, doc="delay until an output is available (s)")
    roll_std_deg: float = option(0.5, ge=0, doc="white-noise σ of roll (deg)")
    pitch_std_deg: float = option(0.5, ge=0, doc="white-noise σ of pitch (deg)")
    yaw_std_deg: float = option(1.5, ge=0, doc="white-noise σ of yaw (deg)")
    yaw_bias_std_deg: float = option(0.5, ge=0, doc="σ of the constant per-episode yaw bias (deg)")
    roll_pitch_bias_std_deg: float = option(
        0.0, ge=0, doc="σ of constant per-episode roll/pitch biases (deg)"
    )


_IDEAL_GNSS = {
    "rate_hz": 1000.0,
    "latency_s": 0.0,
    "horizontal_std": 0.0,
    "vertical_std": 0.0,
    "bias_model": "none",
    "bias_walk_horizontal": 0.0,
    "bias_walk_vertical": 0.0,
}
_IDEAL_ATT = {
    "rate_hz": 1000.0,
    "latency_s": 0.0,
    "roll_std_deg": 0.0,
    "pitch_std_deg": 0.0,
    "yaw_std_deg": 0.0,
    "yaw_bias_std_deg": 0.0,
    "roll_pitch_bias_std_deg": 0.0,
}


@dataclass(frozen=True)
class NavigationConfig(Config):
    """GNSS + attitude; presets ``ideal`` (truth every call), ``rtk`` (cm-level), ``consumer`` (default)."""

    gnss: GnssConfig = option(default_factory=GnssConfig, doc="GNSS receiver")
    attitude: AttitudeConfig = option(default_factory=AttitudeConfig, doc="attitude (IMU/AHRS)")

    PRESETS = {
        "ideal": {"gnss": _IDEAL_GNSS, "attitude": _IDEAL_ATT},
        "rtk": {
            "gnss": {
                "rate_hz": 10.0,
                "latency_s": 0.02,
                "horizontal_std": 0.01,
                "vertical_std": 0.02,
                "bias_model": "random_walk",
                "bias_walk_horizontal": 0.001,
                "bias_walk_vertical": 0.002,
            },
            "attitude": {
                "rate_hz": 100.0,
                "latency_s": 0.01,
                "roll_std_deg": 0.1,
                "pitch_std_deg": 0.1,
                "yaw_std_deg": 0.3,
                "yaw_bias_std_deg": 0.1,
                "roll_pitch_bias_std_deg": 0.0,
            },
        },
        "consumer": {
            "gnss": {
                "rate_hz": 5.0,
                "latency_s": 0.02,
                "horizontal_std": 1.5,
                "vertical_std": 3.0,
                "bias_model": "random_walk",
                "bias_walk_horizontal": 0.05,
                "bias_walk_vertical": 0.1,
            },
            "attitude": {
                "rate_hz": 50.0,
                "latency_s": 0.02,
                "roll_std_deg": 0.5,
                "pitch_std_deg": 0.5,
                "yaw_std_deg": 1.5,
                "yaw_bias_std_deg": 0.5,
                "roll_pitch_bias_std_deg": 0.0,
            },
        },
    }


@dataclass(frozen=True, eq=False)
class NavReading:
    """Navigation reading: the GNSS fix stamped ``t_stamp`` and the attitude stamped ``t_attitude``.

    ``position_world_estimate`` is the fix in the world frame (equal to
    ``geodetic_to_enu(lat, lon, alt, origin)``); angles in rad, quaternion (x, y, z, w).
    """

    t_stamp: float
    lat: float
    lon: float
    alt: float
    position_world_estimate: np.ndarray
    roll: float
    pitch: float
    yaw: float
    quaternion: np.ndarray
    t_attitude: float


@dataclass(frozen=True, slots=True)
class _Fix:
    t: float
    available: float
    lat: float
    lon: float
    alt: float
    position: np.ndarray


@dataclass(frozen=True, slots=True)
class _Att:
    t: float
    available: float
    roll: float
    pitch: float
    yaw: float
    quaternion: np.ndarray


def _lerp(a: float, b: float, s: float) -> float:
    return a + s * (b - a)


def _fraction(t0: float, t1: float, t: float, extrapolate: bool) -> float:
    if t1 <= t0:
        return 1.0
    s = (t - t0) / (t1 - t0)
    return s if extrapolate else min(max(s, 0.0), 1.0)


def interpolate_nav(a: NavReading, b: NavReading, t: float, extrapolate: bool = False) -> NavReading:
    """The reading at time ``t`` between ``a`` and ``b``: linear in position, slerp in attitude.

    Position and attitude use their own stamps. Without ``extrapolate`` the fraction is clamped
    to [0, 1] (the nearer reading is held outside the interval).
    """
    sg = _fraction(a.t_stamp, b.t_stamp, t, extrapolate)
    sa = _fraction(a.t_attitude, b.t_attitude, t, extrapolate)
    q = slerp(a.quaternion, b.quaternion, sa)  # slerp's formula also extrapolates along the same rotation
    roll, pitch, yaw = quat_to_euler(q)
    pos = a.position_world_estimate + sg * (b.position_world_estimate - a.position_world_estimate)
    return NavReading(
        _lerp(a.t_stamp, b.t_stamp, sg),
        _lerp(a.lat, b.lat, sg),
        _lerp(a.lon, b.lon, sg),
        _lerp(a.alt, b.alt, sg),
        pos,
        float(roll),
        float(pitch),
        float(yaw),
        q,
        _lerp(a.t_attitude, b.t_attitude, sa),
    )


class NavigationSensors:
    """The observer's GNSS and attitude sensors: feed the truth to :meth:`update`, read :meth:`latest`."""

    def __init__(
        self,
        config: NavigationConfig | None,
        rng: np.random.Generator,
        origin: GeodeticOrigin | None = None,
        history: int = 256,
    ):
        self.config = config or NavigationConfig()
        self.origin = origin or GeodeticOrigin()
        if not isinstance(self.origin, GeodeticOrigin):
            raise ValueError(f"origin: {origin!r} is not allowed; expected a GeodeticOrigin")
        self._history = int(history)
        self.reset(rng)

    def reset(self, rng: np.random.Generator | None = None) -> None:
        """Start an episode: clear readings, draw the per-episode biases, restart the schedules."""
        if rng is not None:
            if not isinstance(rng, np.random.Generator):
                raise ValueError(f"rng: {rng!r} is not allowed; expected a numpy.random.Generator")
            self.rng = rng
        g, a = self.config.gnss, self.config.attitude
        self._fixes: deque[_Fix] = deque(maxlen=self._history)
        self._atts: deque[_Att] = deque(maxlen=self._history)
        self._next_g = 0
        self._next_a = 0
        self._last_t = -math.inf
        self._bias_t = math.nan
        std0 = np.array([g.bias_std_horizontal, g.bias_std_horizontal, g.bias_std_vertical])
        self._gnss_bias = self.rng.standard_normal(3) * std0 if g.bias_model != "none" else np.zeros(3)
        rp = math.radians(a.roll_pitch_bias_std_deg)
        self._att_bias = self.rng.standard_normal(3) * np.array([rp, rp, math.radians(a.yaw_bias_std_deg)])

    @property
    def gnss_bias(self) -> np.ndarray:
        """Current GNSS bias (ENU, m) — diagnostics and tests only."""
        return self._gnss_bias.copy()

    @property
    def attitude_bias(self) -> np.ndarray:
        """This episode's constant (roll, pitch, yaw) bias (rad) — diagnostics and tests only."""
        return self._att_bias.copy()

    def _advance_bias(self, t: float) -> None:
        g = self.config.gnss
        dt = 0.0 if math.isnan(self._bias_t) else t - self._bias_t
        self._bias_t = t
        if dt <= 0 or g.bias_model == "none":
            return
        if g.bias_model == "random_walk":
            walk = np.array([g.bias_walk_horizontal, g.bias_walk_horizontal, g.bias_walk_vertical])
            self._gnss_bias = self._gnss_bias + self.rng.standard_normal(3) * walk * math.sqrt(dt)
        else:
            phi = math.exp(-dt / g.bias_time_constant_s)
            std = np.array([g.bias_std_horizontal, g.bias_std_horizontal, g.bias_std_vertical])
            self._gnss_bias = phi * self._gnss_bias + self.rng.standard_normal(3) * std * math.sqrt(
                1 - phi * phi
            )

    def update(self, t: float, true_position_world: np.ndarray, true_quaternion: np.ndarray) -> None:
        """Give the sensors the truth at time ``t`` (s); samples whatever stream is due."""
        if not math.isfinite(t) or t < self._last_t:
            raise ValueError(
                f"t: {t!r} is not allowed; expected a finite time >= the previous update "
                f"({self._last_t}); call reset() for a new episode"
            )
        self._last_t = t
        g, a = self.config.gnss, self.config.attitude
        if t >= self._next_g / g.rate_hz - 1e-9:
            self._next_g = math.floor(t * g.rate_hz + 1e-9) + 1
            p = np.asarray(true_position_world, dtype=float)
            if p.shape != (3,) or not np.all(np.isfinite(p)):
                raise ValueError(
                    f"true_position_world: {true_position_world!r} is not allowed; expected 3 numbers"
                )
            self._advance_bias(t)
            noise = self.rng.standard_normal(3) * np.array(
                [g.horizontal_std, g.horizontal_std, g.vertical_std]
            )
            meas = p + self._gnss_bias + noise
            lat, lon, alt = enu_to_geodetic(meas, self.origin)
            meas.setflags(write=False)
            avail = t if not self._fixes else t + g.latency_s
            self._fixes.append(_Fix(t, avail, float(lat), float(lon), float(alt), meas))
        if t >= self._next_a / a.rate_hz - 1e-9:
            self._next_a = math.floor(t * a.rate_hz + 1e-9) + 1
            roll, pitch, yaw = quat_to_euler(np.asarray(true_quaternion, dtype=float))
            sig = np.radians([a.roll_std_deg, a.pitch_std_deg, a.yaw_std_deg])
            n = self.rng.standard_normal(3) * sig + self._att_bias
            r, pi, y = roll + n[0], pitch + n[1], wrap_angle(yaw + n[2])
            q = euler_to_quat(float(r), float(pi), float(y))
            q.setflags(write=False)
            avail = t if not self._atts else t + a.latency_s
            self._atts.append(_Att(t, avail, float(r), float(pi), float(y), q))

    @staticmethod
    def _newest(stream: deque, t: float) -> int:
        for i in range(len(stream) - 1, -1, -1):
            if stream[i].available <= t + 1e-12:
                return i
        return -1

    @staticmethod
    def _reading(f: _Fix, a: _Att) -> NavReading:
        return NavReading(f.t, f.lat, f.lon, f.alt, f.position, a.roll, a.pitch, a.yaw, a.quaternion, a.t)

    def latest(self, t: float) -> NavReading | None:
        """The most recent reading available at time ``t`` (None before the first update)."""
        i, j = self._newest(self._fixes, t), self._newest(self._atts, t)
        if i < 0 or j < 0:
            return None
        return self._reading(self._fixes[i], self._atts[j])

    def interpolated(
        self, t_query: float, t_now: float | None = None, extrapolate: bool = False
    ) -> NavReading | None:
        """The reading at ``t_query`` interpolated from the readings available at ``t_now`` (default t_query).

        Each stream interpolates between the two available readings around ``t_query``; beyond
        the newest one it holds it, or extrapolates linearly from the two newest if asked.
        """
        t_now = t_query if t_now is None else t_now
        i, j = self._newest(self._fixes, t_now), self._newest(self._atts, t_now)
        if i < 0 or j < 0:
            return None
        f0, f1 = self._pair(self._fixes, i, t_query)
        a0, a1 = self._pair(self._atts, j, t_query)
        r0, r1 = self._reading(f0, a0), self._reading(f1, a1)
        return interpolate_nav(r0, r1, t_query, extrapolate=extrapolate)

    @staticmethod
    def _pair(stream: deque, newest: int, t: float) -> tuple:
        stamps = [stream[k].t for k in range(newest + 1)]
        k = bisect.bisect_right(stamps, t)
        if k == 0:
            return stream[0], stream[0]
        if k > newest:  # after the newest available: hold it or extrapolate from the last two
            return (stream[newest - 1], stream[newest]) if newest > 0 else (stream[newest], stream[newest])
        return stream[k - 1], stream[k]
