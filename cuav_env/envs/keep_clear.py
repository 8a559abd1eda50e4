"""The observer's autopilot keeping clear of other drones (``EnvConfig.keep_clear_m``), below the policy.

A policy commands a velocity towards its target; nothing in that command looks at the other drones in the
air, and pure pursuit flies straight through them. With ``keep_clear_m`` = R the velocity set-point is
changed before it reaches the controller, for every other drone the observer knows of (its pipeline's
trusted tracks other than the one it reports, i.e. beliefs and never the truth in the sensor modes; in a
team also the other observers, where each believes it is): inside 2R its speed towards that drone is
limited to one it can brake from by R (:data:`BRAKING_M_S2`), nothing at R, over all of them together and
the airframe's speed, climb and descent limits; inside R a push away is added, up to the full speed at
contact. It keeps clear; it does not plan around: a drone hovering on the line to the target stops a
pure-pursuit observer at about R. The policy's action (its observation's previous action, the reward's
smoothness term) is what it commanded.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

BRAKING_M_S2 = 2.0
"""The deceleration the closing speed is planned with: at most sqrt(2 a (d - R)) towards a drone d away, so the
observer can stop by R (a gentle figure: the velocity loop lags the set-point)."""
CANCEL_PASSES = 8
"""Passes of the limiting over all the other drones and the airframe's limits (alternating projections): each
pass can undo a little of another's (two drones at once, a climb limit); a few leave next to nothing."""


def keep_clear(setpoint: tuple[float, float, float], own: np.ndarray | None, others: Sequence[np.ndarray],
               radius_m: float, max_speed: float, max_climb: float, max_descent: float
               ) -> tuple[float, float, float]:
    """The world velocity set-point ``setpoint`` (m/s) changed to keep ``radius_m`` from each of ``others``
    (world positions), seen from ``own`` (the observer's position as it believes it; None: unknown, the
    set-point is returned as it is)."""
    v = np.asarray(setpoint, dtype=float).copy()
    if own is None:
        return float(v[0]), float(v[1]), float(v[2])
    r = float(radius_m)
    near = []  # (unit vector away from the drone, distance)
    for p in others:
        d = np.asarray(own, dtype=float) - np.asarray(p, dtype=float)
        dist = float(np.linalg.norm(d))
        if 1e-6 < dist < 2.0 * r:
            near.append((d / dist, dist))
    if not near:
        return float(v[0]), float(v[1]), float(v[2])

    def clip(u: np.ndarray) -> np.ndarray:
        horizontal = math.hypot(u[0], u[1])
        if horizontal > max_speed:
            u[:2] *= max_speed / horizontal
        u[2] = min(max(u[2], -max_descent), max_climb)
        return u

    for _ in range(CANCEL_PASSES):  # each step a projection onto "closing on it no faster than it can stop by R"
        for away, dist in near:
            closing = -float(v @ away)  # speed towards that drone
            allowed = math.sqrt(2.0 * BRAKING_M_S2 * max(0.0, dist - r))
            if closing > allowed:
                v += (closing - allowed) * away
        v = clip(v)
    push = sum((max_speed * (r - dist) / r * away for away, dist in near if dist < r), np.zeros(3))
    v = clip(v + push)
    return float(v[0]), float(v[1]), float(v[2])
