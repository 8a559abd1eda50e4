"""The observer's own position: a velocity-aided constant-velocity filter over the GNSS fixes."""

from __future__ import annotations

import math

import numpy as np

from perception.tracking import process_noise


class OwnStateFilter:
    """The observer's own position and velocity (world ENU): a CV Kalman filter fed by GNSS fixes and,
    when available, velocity measurements (the autopilot's GNSS-Doppler/inertial velocity).

    Velocity aiding makes the position estimate smooth (its error then drifts slowly with the GNSS
    bias instead of jumping with every fix), which is what keeps relative positions consistent.
    A fix stamped before the filter's time is moved forward along the estimated velocity.
    """

    def __init__(self, accel_std: float = 3.0, init_speed_std: float = 5.0):
        self.accel_std = accel_std
        self.init_speed_std = init_speed_std
        self.x: np.ndarray | None = None
        self.P = np.eye(6)
        self.t = -math.inf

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
        self.x = F @ self.x
        self.P = F @ self.P @ F.T + process_noise(dt, self.accel_std)
        self.t = t

    def _update(self, H: np.ndarray, z: np.ndarray, R: np.ndarray) -> None:
        assert self.x is not None
        S = H @ self.P @ H.T + R
        K = self.P @ H.T @ np.linalg.inv(S)
        self.x = self.x + K @ (z - H @ self.x)
        self.P = (np.eye(6) - K @ H) @ self.P
        self.P = 0.5 * (self.P + self.P.T)

    def add_fix(self, t: float, position: np.ndarray, R: np.ndarray) -> None:
        """A GNSS fix (world ENU, m) with covariance ``R`` stamped ``t``."""
        z = np.asarray(position, dtype=float)
        if self.x is None:
            self.x = np.concatenate([z, np.zeros(3)])
            self.P = np.zeros((6, 6))
            self.P[:3, :3] = R
            self.P[3:, 3:] = self.init_speed_std**2 * np.eye(3)
            self.t = t
            return
        if t > self.t:
            self._predict(t)
        else:  # late: compare with the state moved back along the velocity
            z = z + (self.t - t) * self.x[3:]
        self._update(np.hstack([np.eye(3), np.zeros((3, 3))]), z, R)

    def add_velocity(self, t: float, velocity: np.ndarray, R: np.ndarray) -> None:
        """A velocity measurement (world ENU, m/s) with covariance ``R`` at ``t`` (ignored before the first fix)."""
        if self.x is None:
            return
        self._predict(t)
        self._update(np.hstack([np.zeros((3, 3)), np.eye(3)]), np.asarray(velocity, dtype=float), R)

    def state_at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(position, velocity, position covariance) at ``t`` (linear extrapolation either way)."""
        assert self.x is not None
        dt = t - self.t
        pos = self.x[:3] + dt * self.x[3:]
        P = self.P[:3, :3] + (dt * dt) * self.P[3:, 3:] + dt * (self.P[:3, 3:] + self.P[3:, :3])
        if dt > 0:
            P = P + process_noise(dt, self.accel_std)[:3, :3]
        return pos, self.x[3:].copy(), P
