"""The observer's own position: a velocity-aided constant-velocity filter over the GNSS fixes
(:class:`OwnStateFilter`), and :class:`OwnPosition`, what the pipeline asks of it: the own state at a time
(the filter's, or the latest navigation sample's without fixes) and the own-position error that every
camera measurement shares."""

from __future__ import annotations

import math

import numpy as np

from perception.pipeline.config import NavigationNoise
from perception.pipeline.records import NavSample
from perception.tracking import process_noise

OwnState = tuple[np.ndarray, np.ndarray, np.ndarray]
_H_POSITION = np.hstack([np.eye(3), np.zeros((3, 3))])
_H_VELOCITY = np.hstack([np.zeros((3, 3)), np.eye(3)])


class OwnStateFilter:
    """The observer's own position and velocity (world ENU): a CV Kalman filter fed by GNSS fixes and,
    when available, velocity measurements (the autopilot's GNSS-Doppler/inertial velocity).

    Velocity aiding makes the position estimate smooth (its error then drifts slowly with the GNSS
    bias instead of jumping with every fix), which is what keeps relative positions consistent.
    A fix stamped before the filter's time is moved forward along the estimated velocity.

    The filter takes every fix's error as fresh noise, but part of it is the GNSS bias, which moves slowly
    and which no fix reveals. With ``bias`` (the assumed :class:`NavigationNoise`), the covariance of the
    filter's actual error is carried beside its own (a consider analysis: the bias's covariance and its
    cross-covariance with the state are propagated through the filter's own gains, which it leaves as they
    are); :meth:`error_cov_at` reads it. Without ``bias`` the two are the same.
    """

    def __init__(self, accel_std: float = 3.0, init_speed_std: float = 5.0, bias: NavigationNoise | None = None):
        self.accel_std = accel_std
        self.init_speed_std = init_speed_std
        self.bias = bias
        self._white = bias.gnss_white_cov if bias is not None else None  # a fix's fresh part, fixed per config
        self.x: np.ndarray | None = None
        self.P = np.eye(6)
        self.t = -math.inf
        # the consider analysis: the actual error's covariance, its cross-covariance with the bias, the bias's
        self.P_err = np.eye(6)
        self.P_xb = np.zeros((6, 3))
        self.P_bb = np.zeros((3, 3))

    @property
    def initialized(self) -> bool:
        """Whether a first fix has arrived."""
        return self.x is not None

    def _predict(self, t: float) -> None:
        dt = t - self.t
        if dt <= 0 or self.x is None:
            return
        F = np.eye(6)
        F[:3, 3:] = dt * np.eye(3)
        Q = process_noise(dt, self.accel_std)
        self.x = F @ self.x
        self.P = F @ self.P @ F.T + Q
        if self.bias is not None:
            phi, q = self.bias.gnss_bias_step(dt)
            self.P_err = F @ self.P_err @ F.T + Q
            self.P_xb = (F @ self.P_xb) * phi
            self.P_bb = self.P_bb * np.outer(phi, phi) + np.diag(q)
        self.t = t

    def _update(self, H: np.ndarray, z: np.ndarray, R: np.ndarray, R_white: np.ndarray | None = None) -> None:
        """One update with the filter's own gain; ``R_white`` (fixes only) is the fresh part of a fix's error,
        the rest being the bias b: the error e = x̂ - x becomes (I - KH) e + K b + K w in the consider analysis."""
        assert self.x is not None
        S = H @ self.P @ H.T + R
        K = self.P @ H.T @ np.linalg.inv(S)
        self.x = self.x + K @ (z - H @ self.x)
        self.P = (np.eye(6) - K @ H) @ self.P
        self.P = 0.5 * (self.P + self.P.T)
        if self.bias is not None:
            A = np.eye(6) - K @ H
            if R_white is None:  # a velocity: no bias in it
                self.P_err = A @ self.P_err @ A.T + K @ R @ K.T
                self.P_xb = A @ self.P_xb
            else:
                cross = A @ self.P_xb @ K.T
                self.P_err = A @ self.P_err @ A.T + K @ (self.P_bb + R_white) @ K.T + cross + cross.T
                self.P_xb = A @ self.P_xb + K @ self.P_bb
            self.P_err = 0.5 * (self.P_err + self.P_err.T)

    def add_fix(self, t: float, position: np.ndarray, R: np.ndarray) -> None:
        """A GNSS fix (world ENU, m) with covariance ``R`` stamped ``t``."""
        z = np.asarray(position, dtype=float)
        if self.x is None:
            self.x = np.concatenate([z, np.zeros(3)])
            self.P = np.zeros((6, 6))
            self.P[:3, :3] = R
            self.P[3:, 3:] = self.init_speed_std**2 * np.eye(3)
            if self.bias is not None:  # the first fix's error: its fresh noise plus the bias
                self.P_bb = self.bias.gnss_bias_cov0
                self.P_err = self.P.copy()
                self.P_err[:3, :3] = self._white + self.P_bb
                self.P_xb = np.vstack([self.P_bb, np.zeros((3, 3))])
            self.t = t
            return
        if t > self.t:
            self._predict(t)
        else:
            # late: compare with the state moved back along the velocity (the consider analysis, like the
            # filter, leaves out the velocity error times that lag: ~1 mm)
            z = z + (self.t - t) * self.x[3:]
        self._update(_H_POSITION, z, R, self._white)

    def add_velocity(self, t: float, velocity: np.ndarray, R: np.ndarray) -> None:
        """A velocity measurement (world ENU, m/s) with covariance ``R`` at ``t`` (ignored before the first fix)."""
        if self.x is None:
            return
        self._predict(t)
        self._update(_H_VELOCITY, np.asarray(velocity, dtype=float), R)

    def _position_cov_at(self, P: np.ndarray, t: float) -> np.ndarray:
        dt = t - self.t
        out = P[:3, :3] + (dt * dt) * P[3:, 3:] + dt * (P[:3, 3:] + P[3:, :3])
        if dt > 0:
            out = out + process_noise(dt, self.accel_std)[:3, :3]
        return out

    def state_at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(position, velocity, position covariance) at ``t`` (linear extrapolation either way)."""
        assert self.x is not None
        pos = self.x[:3] + (t - self.t) * self.x[3:]
        return pos, self.x[3:].copy(), self._position_cov_at(self.P, t)

    def error_cov_at(self, t: float) -> np.ndarray:
        """Covariance (3x3) of the position estimate's actual error at ``t``, the GNSS bias included (the
        filter's own covariance without ``bias``)."""
        assert self.x is not None
        return self._position_cov_at(self.P_err if self.bias is not None else self.P, t)


class OwnPosition:
    """The observer's own state as the pipeline uses it: GNSS fixes and velocities through
    :class:`OwnStateFilter` (``use_filter``; without it, or before the first fix, the latest navigation
    sample's position with the GNSS covariance), and :meth:`common_cov`, the own-position error that every
    camera measurement of a frame carries alike."""

    def __init__(self, navigation: NavigationNoise, accel_std: float, use_filter: bool = True):
        self.navigation = navigation
        self.use_filter = use_filter
        # without a bias model the actual error's covariance is the filter's own: nothing to carry beside it
        self.filter = OwnStateFilter(accel_std, bias=navigation if navigation.gnss_bias_model != "none" else None)
        self.last_nav: NavSample | None = None
        self.first_nav_t = math.nan

    def add_fix(self, t: float, position: np.ndarray) -> None:
        """A GNSS fix (world ENU, m) stamped ``t`` (ignored without the filter)."""
        if self.use_filter:
            self.filter.add_fix(t, position, self.navigation.position_cov)

    def add_velocity(self, t: float, velocity: np.ndarray, R: np.ndarray) -> None:
        """A velocity measurement (world ENU, m/s) with covariance ``R`` (ignored without the filter)."""
        if self.use_filter:
            self.filter.add_velocity(t, velocity, R)

    def note_nav(self, nav: NavSample) -> None:
        """The frame's navigation sample: the own position while the filter has no fix (or is off)."""
        if self.last_nav is None:
            self.first_nav_t = nav.t
        self.last_nav = nav

    def state(self, t: float, nav: NavSample | None = None) -> OwnState | None:
        """(position, velocity, position covariance) at ``t``: the filter's, else ``nav`` (or the latest
        sample), else None."""
        if self.filter.initialized:
            return self.filter.state_at(t)
        nav = nav if nav is not None else self.last_nav
        if nav is None:
            return None
        return nav.position.copy(), np.zeros(3), self.navigation.position_cov

    def common_cov(self, t: float) -> np.ndarray | None:
        """Covariance (3x3, m²) of the own-position error at ``t``: the filter's actual error, the GNSS bias
        included (:meth:`OwnStateFilter.error_cov_at`); without fixes, one sample's: its GNSS covariance plus
        what the bias has walked since the first sample. None before any fix or sample.

        Every camera measurement of a frame is offset by this same error, so a track fed by them averages
        it down as if it were fresh noise; the world position of such a track is as uncertain as this at
        least (:attr:`TargetEstimate.world_covariance`)."""
        if self.filter.initialized:
            return self.filter.error_cov_at(t)
        if self.last_nav is None:
            return None
        _, walked = self.navigation.gnss_bias_step(max(t - self.first_nav_t, 0.0))
        return self.navigation.position_cov + np.diag(walked)
