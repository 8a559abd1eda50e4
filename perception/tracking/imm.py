"""Interacting multiple model (IMM) filter: constant velocity + hover, for targets that stop.

A multirotor intruder often hovers (SPEC §6's flight tests are mostly hovers). One constant-
velocity filter must keep its process noise large enough for the manoeuvres, so while the target
hovers and the camera loses it (a 3–5 px Phantom at 70–100 m is detected in few frames) the
track drifts on radar. The IMM runs two models on the same state (x, y, z, vx, vy, vz):

* ``cv``: the constant-velocity model of :class:`~perception.tracking.kalman.ConstantVelocityKF`
  (white-noise acceleration ``accel_std``);
* ``hover``: near-constant position: p' = p + w_p (σ ``hover_position_std`` m/√s), v' = w_v
  (σ ``hover_speed_std``), i.e. the target holds its position and its velocity is small noise,

mixed at every measurement with the Markov switching probabilities of a two-state continuous-time
chain with mean sojourn times ``mean_move_s`` / ``mean_hover_s`` (so the transition matrix depends
on the variable dt between measurements). The equations are the standard IMM (Blom & Bar-Shalom
1988), the same as filterpy's ``IMMEstimator`` (checked against it in the tests at a fixed rate),
in plain numpy for speed. Gating and the speed/acceleration checks run on the combined prediction
and, when that rejects a measurement, on the constant-velocity model's (a union gate).
Late measurements are re-ordered exactly as in the CV filter (the snapshots carry the model states
and mode probabilities). With ``correlation_time_s`` each model carries its own cross-covariance with
the correlated score (the CV filter's Schmidt consider state), mixed like the states (the score's
mean is 0 in every model, so the mixing adds no spread term).
"""

from __future__ import annotations

import math

import numpy as np

from perception.tracking.gating import inv3_det
from perception.tracking.kalman import ConstantVelocityKF, _Eval
from perception.tracking.kalman_config import KalmanConfig
from perception.tracking.measurements import PositionMeasurement

MODES = ("cv", "hover")
_DIAG_P, _DIAG_V = np.arange(3), np.arange(3, 6)


def transition_matrix(dt: float, mean_move_s: float, mean_hover_s: float) -> np.ndarray:
    """M[i, j] = P(mode j at t + dt | mode i at t) for modes (cv, hover): the two-state Markov chain
    leaving cv at rate 1/mean_move_s and hover at rate 1/mean_hover_s."""
    a, b = 1.0 / mean_move_s, 1.0 / mean_hover_s
    lam = a + b
    e = 1.0 - math.exp(-lam * dt)
    p_cv_hover, p_hover_cv = a / lam * e, b / lam * e
    return np.array([[1.0 - p_cv_hover, p_cv_hover], [p_hover_cv, 1.0 - p_hover_cv]])


class IMMKF(ConstantVelocityKF):
    """Two-model (cv, hover) IMM with the CV filter's interface, gating and late-measurement handling.

    :attr:`x` / :attr:`P` are the combined (moment-matched) estimate; :attr:`mode_probabilities`
    the posterior probability of each model of :data:`MODES`.
    """

    def __init__(self, config: KalmanConfig | None = None, first: PositionMeasurement | None = None):
        cfg = config or KalmanConfig()
        self._xs = np.zeros((2, 6))
        self._Ps = np.stack([np.eye(6), np.eye(6)])
        self._mu = np.array([1.0 - cfg.initial_hover_probability, cfg.initial_hover_probability])
        self._Cs: np.ndarray | None = None  # (2, 6) per-model cov(state error, correlated score)
        super().__init__(cfg, first)

    @property
    def mode_probabilities(self) -> dict[str, float]:
        """Posterior probability of each motion model."""
        return {name: float(p) for name, p in zip(MODES, self._mu, strict=True)}

    # ---- model algebra (two models written out: this is the per-measurement hot path) -----
    def _hover_predict(self, x: np.ndarray, P: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """p' = p + w_p, v' = w_v: F = [[I, 0], [0, 0]], Q = diag(σ_p²·dt, σ_v²); or, with
        ``hover_accel_std``, a constant-velocity model with that acceleration noise."""
        cfg = self.config
        if cfg.hover_accel_std is not None:
            return self._predict(x, P, dt, cfg.hover_accel_std**2)
        xp = np.zeros(6)
        xp[:3] = x[:3]
        Pp = np.zeros((6, 6))
        Pp[:3, :3] = P[:3, :3]
        Pp[_DIAG_P, _DIAG_P] += cfg.hover_position_std**2 * dt
        Pp[_DIAG_V, _DIAG_V] = cfg.hover_speed_std**2
        return xp, Pp

    def _hover_predict_C(self, C: np.ndarray, dt: float) -> np.ndarray:
        """The hover model's cross-covariance prediction: φ F C with F = [[I, 0], [0, 0]] (or the quiet CV)."""
        if self.config.hover_accel_std is not None:
            return self._predict_C(C, dt)
        out = np.zeros(6)
        out[:3] = math.exp(-dt / self._tau) * C[:3]
        return out

    def _mix_predict(self, modes: tuple, dt: float
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
        """Mixing and per-model prediction over ``dt``: (xs, Ps, predicted mode probabilities cbar, Cs)."""
        xs, Ps, mu, Cs = modes
        cfg = self.config
        (m00, m01), (m10, m11) = transition_matrix(dt, cfg.mean_move_s, cfg.mean_hover_s).tolist()
        mu0, mu1 = float(mu[0]), float(mu[1])
        c0, c1 = mu0 * m00 + mu1 * m10, mu0 * m01 + mu1 * m11  # predicted mode probabilities
        d = xs[0] - xs[1]
        dd = d[:, None] * d[None, :]
        out_x, out_P = np.empty((2, 6)), np.empty((2, 6, 6))
        out_C = None if Cs is None else np.empty((2, 6))
        # omega[i, j] = P(was i | now j) = M[i, j] mu_i / c_j
        for j, (w0, w1, predict, predict_C) in enumerate((
                (mu0 * m00 / c0, mu1 * m10 / c0, ConstantVelocityKF._predict, ConstantVelocityKF._predict_C),
                (mu0 * m01 / c1, mu1 * m11 / c1, IMMKF._hover_predict, IMMKF._hover_predict_C))):
            x0 = w0 * xs[0] + w1 * xs[1]
            P0 = w0 * Ps[0] + w1 * Ps[1] + (w0 * w1) * dd  # Σ w_i (x_i − x0)(x_i − x0)ᵀ for two models
            out_x[j], out_P[j] = predict(self, x0, P0, dt)
            if Cs is not None:
                out_C[j] = predict_C(self, w0 * Cs[0] + w1 * Cs[1], dt)
        return out_x, out_P, np.array([c0, c1]), out_C

    @staticmethod
    def _combine(xs: np.ndarray, Ps: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Moment-matched mixture of the two models with weights ``w``."""
        w0, w1 = float(w[0]), float(w[1])
        d = xs[0] - xs[1]
        return w0 * xs[0] + w1 * xs[1], w0 * Ps[0] + w1 * Ps[1] + (w0 * w1) * (d[:, None] * d[None, :])

    # ---- overrides of the CV filter -------------------------------------------------------
    def _predict_estimate(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """The combined estimate predicted ``dt`` > 0 ahead (mixing, both models, moment matching)."""
        xs, Ps, cbar, _ = self._mix_predict((self._xs, self._Ps, self._mu, self._Cs), dt)
        return self._combine(xs, Ps, cbar)

    def _evaluate(self, m: PositionMeasurement, state: tuple) -> _Eval:
        t0, x, P = state[:3]
        modes = state[6]
        dt = m.t - t0
        if dt > 0:
            xs, Ps, cbar, Cs = self._mix_predict(modes, dt)
        else:
            dt, (xs, Ps, cbar, Cs) = 0.0, modes
        xp, Pp = self._combine(xs, Ps, cbar)
        L = self._consider(m)
        Cp = None if Cs is None else float(cbar[0]) * Cs[0] + float(cbar[1]) * Cs[1]
        ev = self._check(m, x, P, xp, Pp, dt, self._gate_R(m, L, Cp))
        if ev.reason != "accepted":
            # union gate: a measurement the constant-velocity model accepts is kept even when the
            # hover-dominated mixture rejects it; otherwise a target that starts to move after a hover
            # is gated out before its innovations can switch the mode (with precise angles, within frames)
            ev_cv = self._check(m, x, P, xs[0], Ps[0], dt, self._gate_R(m, L, None if Cs is None else Cs[0]))
            if ev_cv.reason == "accepted":
                ev = ev_cv
        ev.modes = (xs, Ps, cbar, Cs)
        ev.L = L
        return ev

    def _apply(self, m: PositionMeasurement, ev: _Eval) -> None:
        xs_p, Ps_p, cbar, Cs_p = ev.modes
        L = ev.L
        y = m.z - xs_p[:, :3]  # (2, 3): both models at once
        S = Ps_p[:, :3, :3] + m.R_total  # a correlated part this filter does not model is taken as white
        if L is not None:  # Schmidt consider of the correlated score, per model (kalman.py)
            cross = Cs_p[:, :3, None] * L[None, None, :]  # (2, 3, 3): H C Lᵀ
            S = S + cross + cross.transpose(0, 2, 1)
        (Si0, det0), (Si1, det1) = inv3_det(S[0]), inv3_det(S[1])
        Sinv = np.array([Si0, Si1])
        if L is None:
            K = Ps_p[:, :, :3] @ Sinv  # (2, 6, 3)
            Ps = Ps_p - K @ Ps_p[:, :3, :]
        else:
            K = (Ps_p[:, :, :3] + Cs_p[:, :, None] * L[None, None, :]) @ Sinv  # (P Hᵀ + C Lᵀ) S⁻¹
            Ps = Ps_p - K @ (Ps_p[:, :3, :] + L[None, :, None] * Cs_p[:, None, :])  # K (H P + L Cᵀ)
        Cs = None
        if Cs_p is not None:
            HC_L = Cs_p[:, :3] if L is None else Cs_p[:, :3] + L
            Cs = Cs_p - (K @ HC_L[:, :, None])[:, :, 0]
        xs = xs_p + (K @ y[:, :, None])[:, :, 0]
        Ps = 0.5 * (Ps + Ps.transpose(0, 2, 1))
        self._clamp(xs[0])
        self._clamp(xs[1])
        q0, q1 = (y[:, None, :] @ Sinv @ y[:, :, None]).ravel().tolist()
        # posterior mode probabilities from the Gaussian likelihoods N(y; 0, S) of each model,
        # floored so that neither model dies (a mode at 0 never returns)
        log_ratio = -0.5 * (q0 - q1 + math.log(det0 / det1))  # log L_cv − log L_hover
        p_hover = 1.0 / (1.0 + cbar[0] / cbar[1] * math.exp(min(log_ratio, 700.0)))
        floor = self.config.min_mode_probability
        p_hover = min(max(p_hover, floor), 1.0 - floor)
        mu = np.array([1.0 - p_hover, p_hover])
        self._xs, self._Ps, self._mu, self._Cs = xs, Ps, mu, Cs
        self.x, self.P = self._combine(xs, Ps, mu)
        if Cs is not None:
            self.C = mu[0] * Cs[0] + mu[1] * Cs[1]
        self.t = m.t
        self.n_updates += 1
        self.last_update_t = m.t

    def _initialize(self, m: PositionMeasurement) -> None:
        super()._initialize(m)
        self._xs = np.stack([self.x, self.x])
        self._Ps = np.stack([self.P, self.P])
        self._Cs = None if self.C is None else np.stack([self.C, self.C])
        p = self.config.initial_hover_probability
        self._mu = np.array([1.0 - p, p])

    def _snapshot(self) -> tuple:
        return (*super()._snapshot()[:6], (self._xs, self._Ps, self._mu, self._Cs))

    def _restore(self, snap: tuple) -> None:
        super()._restore(snap)
        self._xs, self._Ps, self._mu, self._Cs = snap[6]


def make_filter(config: KalmanConfig | None = None, first: PositionMeasurement | None = None
                ) -> ConstantVelocityKF:
    """The filter ``config.motion`` names: :class:`ConstantVelocityKF` ('cv') or :class:`IMMKF` ('imm')."""
    cfg = config or KalmanConfig()
    return IMMKF(cfg, first) if cfg.motion == "imm" else ConstantVelocityKF(cfg, first)


__all__ = ["MODES", "IMMKF", "make_filter", "transition_matrix"]
