"""The observer's autopilot keeping clear of other drones (``EnvConfig.keep_clear_m``), below the policy.

A policy commands a velocity towards its target; nothing in that command looks at the other drones in the
air, and pure pursuit flies straight through them. With ``keep_clear_m`` = R the velocity set-point is
changed before it reaches the controller, for every other drone the observer knows of (its pipeline's
confirmed tracks other than the one it reports, i.e. beliefs and never the truth in the sensor modes; in a
team also the other observers, whose own positions the fleet reports): inside 2R the part of the set-point
that closes on it is cancelled, progressively and fully at R; inside R a push away is added, up to the full
speed at contact. The result is clipped to the airframe's speed, climb and descent limits. The policy's
action (its observation's previous action, the reward's smoothness term) is what it commanded.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np


def keep_clear(setpoint: tuple[float, float, float], own: np.ndarray | None, others: Sequence[np.ndarray],
               radius_m: float, max_speed: float, max_climb: float, max_descent: float
               ) -> tuple[float, float, float]:
    """The world velocity set-point ``setpoint`` (m/s) changed to keep ``radius_m`` from each of ``others``
    (world positions), seen from ``own`` (the observer's position as it believes it; None: unknown, the
    set-point is returned as it is)."""
    v = np.asarray(setpoint, dtype=float).copy()
    if own is None:
        return float(v[0]), float(v[1]), float(v[2])
    own = np.asarray(own, dtype=float)
    r = float(radius_m)
    for p in others:
        d = own - np.asarray(p, dtype=float)
        dist = float(np.linalg.norm(d))
        if dist >= 2.0 * r or dist < 1e-6:
            continue
        away = d / dist
        closing = -float(v @ away)  # speed towards the other drone
        if closing > 0:
            v += closing * min(1.0, (2.0 * r - dist) / r) * away
        if dist < r:
            v += max_speed * (r - dist) / r * away
    horizontal = math.hypot(v[0], v[1])
    if horizontal > max_speed:
        v[:2] *= max_speed / horizontal
    v[2] = min(max(v[2], -max_descent), max_climb)
    return float(v[0]), float(v[1]), float(v[2])
