"""Constant-velocity Kalman filter for one target, fusing world-frame position measurements.

State (x, y, z, vx, vy, vz) in the world frame (ENU, m and m/s); measurement (x, y, z) with a
per-measurement covariance R. The filter is a filterpy ``KalmanFilter`` (dim_x 6, dim_z 3) with
F the CV transition and Q from ``Q_discrete_white_noise(2, dt, accel_std², block_size=3,
order_by_dim=False)``, predicted to each measurement's own time stamp (variable dt).

Hot path: with ``hot_path='lean'`` (the default) predict/gate/update run as plain numpy on the
same matrices (identical results to filterpy's predict()/update(), a few times faster); with
``hot_path='filterpy'`` every step calls filterpy's generic ``predict``/``update``.

Each measurement passes three checks before it updates the state, or it is rejected and the
state is left untouched:

* ``gate``: Mahalanobis distance d² = yᵀS⁻¹y above the χ²(3) quantile of ``gate_probability``;
* ``speed``: the target would have to exceed ``max_speed`` to get from the last estimate to the
  measured position: |z − p| > v_max·dt + k·σ, with σ² = uᵀ(P_pp + R)u along the jump u;
* ``accel``: the deviation from the constant-velocity prediction needs more than ``max_accel``:
  |z − p̂| > a_max·dt²/2 + k·σ, σ² = uᵀ(FPFᵀ_pp + R)u (the prediction without process noise).

k is ``physical_sigmas``. A measurement that says where its sensor was (``origin``: the camera's
measurements) passes a fourth check first:

* ``bearing``: the predicted position must not lie behind the sensor along the measurement's
  line of sight (by more than the χ²(1) quantile of ``gate_probability`` in its own σ along the
  line), and its offset *across* that line must pass a χ²(2) gate of the same probability on the
  across-line parts of P and R (R scaled up to the track's range when that is farther); the
  rejection reports that 2-dof d². A monocular range σ can be nearly the range itself (a false alarm
  ranged by its box), and the Cartesian gate then accepts points far along the line, even
  behind the camera; the bearing, which the camera measures well, rules them out.

Correlated measurement error (``correlation_time_s``): a measurement's ``correlated`` part (a
learned range's error, which persists over frames for one target) is a unit-variance score ξ shared
by the track's camera measurements, a first-order Gauss–Markov process with that time constant. The
filter does not estimate ξ (with a camera alone it cannot be told from the range); it carries the
cross-covariance C = cov(x − x̂, ξ) (truth minus estimate) and uses it in the gain and the covariance, a Schmidt
(consider) Kalman filter: S = HPHᵀ + HCLᵀ + LCᵀHᵀ + LLᵀ + R, K = (PHᵀ + CLᵀ)S⁻¹,
P⁺ = P − K(HP + LCᵀ), C⁺ = C − K(HC + L), C predicted as φFC with φ = exp(−dt/τ). So frames that
share an error are not averaged as if they were independent, and P stays the covariance of the
actual error. Without a correlation time the correlated part is taken as white (``R_total``).

After an update the speed estimate is clamped to ``max_speed``
(``clamp_speed``), a projection of the estimate onto the physically possible set.

Out-of-order (late) measurements: the filter keeps the last ``history_length`` measurements
with the state before each. A measurement older than the newest one is inserted at its place in
time, the state is restored to just before it and all later measurements are re-processed (with
their gating) in time order, so the result equals in-order processing exactly. A measurement
older than the whole history is rejected as ``too_old``; one older than the first measurement
of the track (while it is still in the history) re-initialises the track and re-runs the rest.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np
from filterpy.common import Q_discrete_white_noise
from filterpy.kalman import KalmanFilter
from scipy.stats import chi2

from perception.tracking.gating import bearing_d2, inv3
from perception.tracking.kalman_config import KalmanConfig
from perception.tracking.measurements import PositionMeasurement

_I3 = np.eye(3)
_MA = np.kron(np.array([[1.0, 0.0], [0.0, 0.0]]), _I3)
_MB = np.kron(np.array([[0.0, 1.0], [1.0, 0.0]]), _I3)
_MC = np.kron(np.array([[0.0, 0.0], [0.0, 1.0]]), _I3)
_H = np.hstack([_I3, np.zeros((3, 3))])
_QBASIS = np.stack([_MA.ravel(), _MB.ravel(), _MC.ravel()])


@dataclass(frozen=True, slots=True)
class UpdateResult:
    """Outcome of one measurement: ``reason`` is 'init', 'accepted', 'gate', 'bearing', 'speed', 'accel' or
    'too_old'."""

    accepted: bool
    reason: str
    d2: float


@dataclass(slots=True)
class _Eval:
    reason: str
    d2: float
    xp: np.ndarray | None = None
    Pp: np.ndarray | None = None
    y: np.ndarray | None = None
    S: np.ndarray | None = None
    Sinv: np.ndarray | None = None
    dt: float = 0.0
    modes: tuple | None = None  # IMM: per-model predictions and predicted mode probabilities
    C: np.ndarray | None = None  # predicted cross-covariance with the correlated score (consider state)
    L: np.ndarray | None = None  # the measurement's correlated part, when the filter models it


def process_noise(dt: float, accel_std: float) -> np.ndarray:
    """Q (6x6) for state (x, y, z, vx, vy, vz): accel_std²·[[dt⁴/4, dt³/2], [dt³/2, dt²]] per axis.

    Equal to ``Q_discrete_white_noise(2, dt, accel_std**2, block_size=3, order_by_dim=False)``.
    """
    var = accel_std * accel_std
    dt2 = dt * dt
    return (0.25 * var * dt2 * dt2) * _MA + (0.5 * var * dt2 * dt) * _MB + (var * dt2) * _MC


class ConstantVelocityKF:
    """One target's CV Kalman filter; feed it :class:`PositionMeasurement` s through :meth:`process`."""

    def __init__(self, config: KalmanConfig | None = None, first: PositionMeasurement | None = None):
        self.config = config or KalmanConfig()
        self._gate = self.config.gate_threshold
        self._bearing_gate = -2.0 * math.log1p(-self.config.gate_probability)  # the χ²(2) quantile
        self._behind_sigmas = math.sqrt(chi2.ppf(self.config.gate_probability, 1))
        self._accel_var = self.config.accel_std**2
        self._tau = self.config.correlation_time_s
        self._F = np.eye(6)
        self.kf = KalmanFilter(dim_x=6, dim_z=3)
        self.kf.H = _H.copy()
        self.x = np.zeros(6)
        self.P = np.eye(6)
        self.C: np.ndarray | None = None  # cov(state error, correlated score) when correlation_time_s is set
        self.t = -math.inf
        self.initialized = False
        self.n_updates = 0
        self.last_update_t = -math.inf
        # history entries: (measurement, state before it: (t, x, P, n, last_t) or None for the init one)
        self._hist: list[tuple[PositionMeasurement, tuple | None]] = []
        self._hist_t: list[float] = []
        self._cache: tuple | None = None
        if first is not None:
            self.process(first)

    # ---- state access -------------------------------------------------------------------
    @property
    def position(self) -> np.ndarray:
        """Estimated position (3,) at :attr:`t`."""
        return self.x[:3].copy()

    @property
    def velocity(self) -> np.ndarray:
        """Estimated velocity (3,) at :attr:`t`."""
        return self.x[3:].copy()

    def predicted(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(x, P) predicted to ``t`` without changing the filter (the current state if t <= :attr:`t`)."""
        if not self.initialized:
            raise ValueError("predicted: the filter has no state yet; process a measurement first")
        dt = t - self.t
        if dt <= 0:
            return self.x.copy(), self.P.copy()
        return self._predict_estimate(dt)

    # ---- core algebra -------------------------------------------------------------------
    def _predict_estimate(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """The current estimate predicted ``dt`` > 0 ahead."""
        return self._predict(self.x, self.P, dt)

    def _predict(self, x: np.ndarray, P: np.ndarray, dt: float, accel_var: float | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
        """CV prediction of (x, P) over ``dt`` with acceleration variance ``accel_var`` (default: the config's)."""
        F = self._F
        F[0, 3] = F[1, 4] = F[2, 5] = dt
        var = self._accel_var if accel_var is None else accel_var
        dt2 = dt * dt
        Q = (np.array([0.25 * var * dt2 * dt2, 0.5 * var * dt2 * dt, var * dt2]) @ _QBASIS).reshape(6, 6)
        return F @ x, F @ P @ F.T + Q

    def _predict_C(self, C: np.ndarray, dt: float) -> np.ndarray:
        """The cross-covariance with the correlated score predicted over ``dt`` by the CV model: φFC."""
        phi = math.exp(-dt / self._tau)
        out = C * phi
        out[:3] += (phi * dt) * C[3:]
        return out

    def _consider(self, m: PositionMeasurement) -> np.ndarray | None:
        """``m``'s correlated part when this filter models it (the track's own camera, a correlation time)."""
        if self._tau is None or m.correlated is None or m.source != "camera":
            return None
        return m.correlated

    @staticmethod
    def _gate_R(m: PositionMeasurement, L: np.ndarray | None, Cp: np.ndarray | None) -> np.ndarray:
        """The measurement's part of the innovation covariance: S = H P Hᵀ + this."""
        if L is None:
            return m.R_total
        c = np.outer(Cp[:3], L)
        return m.R_total + c + c.T

    def _evaluate(self, m: PositionMeasurement, state: tuple) -> _Eval:
        """Predict ``state`` (a :meth:`_snapshot`) to m.t and run the three checks."""
        t0, x, P = state[:3]
        C = state[5]
        dt = m.t - t0
        if dt > 0:
            xp, Pp = self._predict(x, P, dt)
            Cp = None if C is None else self._predict_C(C, dt)
        else:
            dt, xp, Pp, Cp = 0.0, x, P, C
        L = self._consider(m)
        ev = self._check(m, x, P, xp, Pp, dt, self._gate_R(m, L, Cp))
        ev.C, ev.L = Cp, L
        return ev

    def _check(self, m: PositionMeasurement, x: np.ndarray, P: np.ndarray, xp: np.ndarray, Pp: np.ndarray,
               dt: float, R: np.ndarray) -> _Eval:
        """Gate, speed and acceleration checks of ``m`` against the state (x, P) and its
        prediction (xp, Pp) over ``dt``; ``R`` is the measurement's part of S (:meth:`_gate_R`)."""
        cfg = self.config
        y = m.z - xp[:3]
        S = Pp[:3, :3] + R
        Sinv = inv3(S)
        d2 = float(y @ Sinv @ y)
        if d2 > self._gate:
            return _Eval("gate", d2)
        if m.origin is not None:
            b2 = bearing_d2(m, xp[:3], Pp[:3, :3], self._behind_sigmas)
            if b2 > self._bearing_gate:
                return _Eval("bearing", b2)
        k = cfg.physical_sigmas
        jump = m.z - x[:3]
        dist2 = float(jump @ jump)
        reach = cfg.max_speed * dt
        if dist2 > reach * reach:  # only then can the speed limit bind
            var = float(jump @ (P[:3, :3] + R) @ jump) / dist2  # R's cross terms are at m.t: clamp at 0
            if math.sqrt(dist2) > reach + k * math.sqrt(max(var, 0.0)):
                return _Eval("speed", d2)
        ny2 = float(y @ y)
        slack = 0.5 * cfg.max_accel * dt * dt
        if ny2 > slack * slack:
            var = float(y @ S @ y) / ny2 - 0.25 * self._accel_var * dt**4
            if math.sqrt(ny2) > slack + k * math.sqrt(max(var, 0.0)):
                return _Eval("accel", d2)
        return _Eval("accepted", d2, xp, Pp, y, S, Sinv, dt)

    def _apply(self, m: PositionMeasurement, ev: _Eval) -> None:
        """Update with an accepted evaluation (lean numpy or filterpy's generic KF)."""
        if self.config.hot_path == "filterpy":
            kf = self.kf
            kf.x = self.x.reshape(6, 1).copy()
            kf.P = self.P.copy()
            if ev.dt > 0:
                F = np.eye(6)
                F[:3, 3:] = ev.dt * _I3
                kf.predict(
                    F=F, Q=Q_discrete_white_noise(2, ev.dt, self._accel_var, block_size=3, order_by_dim=False)
                )
            kf.update(m.z.reshape(3, 1), R=m.R_total)
            x, P = kf.x.reshape(6).copy(), kf.P.copy()
        else:
            Pp, Cp, L = ev.Pp, ev.C, ev.L
            if L is None:
                K = Pp[:, :3] @ ev.Sinv
                P = Pp - K @ Pp[:3, :]
            else:  # Schmidt: the correlated score is considered, not estimated
                K = (Pp[:, :3] + np.outer(Cp, L)) @ ev.Sinv
                P = Pp - K @ (Pp[:3, :] + np.outer(L, Cp))
            x = ev.xp + K @ ev.y
            if Cp is not None:
                self.C = Cp - K @ (Cp[:3] if L is None else Cp[:3] + L)
        P += P.T
        P *= 0.5
        self._clamp(x)
        self.x, self.P, self.t = x, P, m.t
        self.n_updates += 1
        self.last_update_t = m.t

    def _clamp(self, x: np.ndarray) -> None:
        """Clamp the speed of state ``x`` (in place) to max_speed when ``clamp_speed``."""
        if self.config.clamp_speed:
            v = x[3:]
            sp2 = float(v @ v)
            if sp2 > self.config.max_speed**2:
                x[3:] = v * (self.config.max_speed / math.sqrt(sp2))

    def _initialize(self, m: PositionMeasurement) -> None:
        self.x = np.concatenate([m.z, np.zeros(3)])
        self.P = np.zeros((6, 6))
        self.P[:3, :3] = m.R_total
        self.P[3:, 3:] = self.config.init_speed_std**2 * _I3
        if self._tau is not None:
            L = self._consider(m)
            self.C = np.zeros(6)
            if L is not None:
                self.C[:3] = -L  # the first position's error x − z = −(L ξ + w): cov(x − x̂, ξ) = −L
        self.t = m.t
        self.initialized = True
        self.n_updates = 1
        self.last_update_t = m.t

    # ---- public steps -------------------------------------------------------------------
    def assess(self, m: PositionMeasurement) -> tuple[str, float]:
        """(reason, d²) that :meth:`process` would give ``m`` now, without changing the filter."""
        if not self.initialized:
            return "init", 0.0
        if not self._hist_t or m.t >= self._hist_t[-1]:
            ev = self._evaluate(m, self._snapshot())
            self._cache = (m, self.x, self.P, ev)  # process(m) right after reuses it
            return ev.reason, ev.d2
        i = bisect.bisect_right(self._hist_t, m.t)
        if i == 0:
            return ("init", 0.0) if self._hist[0][1] is None else ("too_old", math.inf)
        ev = self._evaluate(m, self._hist[i][1])
        return ev.reason, ev.d2

    def process(self, m: PositionMeasurement) -> UpdateResult:
        """Predict to m.t, gate, check the physical limits and update; late measurements are re-ordered."""
        if not self.initialized:
            self._initialize(m)
            self._record(len(self._hist), m, None)
            return UpdateResult(True, "init", 0.0)
        if not self._hist_t or m.t >= self._hist_t[-1]:
            snap = self._snapshot()
            res = self._step(m)
            self._record(len(self._hist), m, snap)
            return res
        return self._process_late(m)

    def _step(self, m: PositionMeasurement) -> UpdateResult:
        c = self._cache
        if c is not None and c[0] is m and c[1] is self.x and c[2] is self.P:
            ev = c[3]  # state arrays are replaced, never mutated: same objects, same evaluation
        else:
            ev = self._evaluate(m, self._snapshot())
        self._cache = None
        if ev.reason != "accepted":
            return UpdateResult(False, ev.reason, ev.d2)
        self._apply(m, ev)
        return UpdateResult(True, "accepted", ev.d2)

    def _snapshot(self) -> tuple:
        return (
            self.t,
            self.x,
            self.P,
            self.n_updates,
            self.last_update_t,
            self.C,
        )  # arrays are replaced, not mutated

    def _restore(self, snap: tuple) -> None:
        self.t, self.x, self.P, self.n_updates, self.last_update_t, self.C = snap[:6]

    def _record(self, i: int, m: PositionMeasurement, snap: tuple | None) -> None:
        self._hist.insert(i, (m, snap))
        self._hist_t.insert(i, m.t)
        excess = len(self._hist) - self.config.history_length
        if excess > 0:
            del self._hist[:excess]
            del self._hist_t[:excess]

    def _process_late(self, m: PositionMeasurement) -> UpdateResult:
        i = bisect.bisect_right(self._hist_t, m.t)
        if i == 0 and self._hist[0][1] is not None:
            return UpdateResult(False, "too_old", math.inf)
        later = self._hist[i:]
        del self._hist[i:]
        del self._hist_t[i:]
        if i == 0:  # older than the track's first measurement: start over from it
            self.initialized = False
            self._initialize(m)
            res = UpdateResult(True, "init", 0.0)
            self._record(0, m, None)
        else:
            self._restore(later[0][1])
            snap = self._snapshot()
            res = self._step(m)
            self._record(len(self._hist), m, snap)
        for old, _ in later:
            snap = self._snapshot()
            self._step(old)
            self._record(len(self._hist), old, snap)
        return res
