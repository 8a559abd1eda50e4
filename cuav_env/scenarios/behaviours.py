"""How a target flies: each behaviour turns the situation into set-points for its drone.

A behaviour is reset once per episode with the env's random generator (every random draw
goes through it) and updated once per control step. It only ever commands its drone
through the controller's position/velocity modes, so every target flies with the same
dynamics as the observer.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, Protocol

import numpy as np

from cuav_env.drones.drone import Drone, DroneState

MIN_ALTITUDE = 5.0  # m above ground: targets never fly lower
Clearance = Callable[[float, float], float]


class Behaviour(Protocol):
    """Interface of a target behaviour."""

    def reset(self, rng: np.random.Generator, start: np.ndarray, observer_start: np.ndarray) -> None: ...

    def update(self, t: float, drone: Drone, target: DroneState, observer: DroneState) -> None: ...


class Hover:
    """Hold the start position (the drone still drifts with disturbances and corrects)."""

    def reset(self, rng: np.random.Generator, start: np.ndarray, observer_start: np.ndarray) -> None:
        self.hold = start.copy()

    def update(self, t: float, drone: Drone, target: DroneState, observer: DroneState) -> None:
        drone.command_position(*self.hold)


class RandomWaypoints:
    """Fly through random waypoints inside a box around the start, at ``speed`` m/s.

    The next waypoint is drawn when the current one is within ``reach`` m; the heading
    follows the direction of flight (a multirotor flying forward, as intruders do).
    Altitudes are above ``clearance(x, y)`` (terrain, trees, buildings) when it is given.
    """

    def __init__(self, speed: float, half_width: float = 60.0, altitude_band: tuple[float, float] = (15.0, 60.0),
                 reach: float = 4.0, clearance: Clearance | None = None):
        self.clearance = clearance
        self.speed = speed
        self.half_width = half_width
        self.altitude_band = altitude_band
        self.reach = reach

    def reset(self, rng: np.random.Generator, start: np.ndarray, observer_start: np.ndarray) -> None:
        self.rng = rng
        self.centre = start.copy()
        self.waypoint = self._draw()

    def _draw(self) -> tuple[float, float, float]:
        h = self.half_width
        lo, hi = self.altitude_band
        dx, dy = self.rng.uniform(-h, h, size=2).tolist()
        x, y = float(self.centre[0]) + dx, float(self.centre[1]) + dy
        base = self.clearance(x, y) if self.clearance is not None else 0.0
        return (x, y, base + float(self.rng.uniform(max(lo, MIN_ALTITUDE), hi)))

    def update(self, t: float, drone: Drone, target: DroneState, observer: DroneState) -> None:
        x, y, z = target.position
        wx, wy, wz = self.waypoint
        if math.dist((wx, wy, wz), (x, y, z)) < self.reach:
            self.waypoint = self._draw()
            wx, wy, wz = self.waypoint
        yaw = math.atan2(wy - y, wx - x) if math.hypot(wx - x, wy - y) > 1.0 else None
        drone.command_position(wx, wy, wz, yaw=yaw, speed=self.speed)


class Evasive(RandomWaypoints):
    """Random waypoints until the observer comes within ``trigger`` m; then break away
    (full speed, away from the observer, with a random sideways and vertical jink drawn once per break)."""

    def __init__(self, speed: float, trigger: float = 30.0, **kwargs: Any):
        super().__init__(speed, **kwargs)
        self.trigger = trigger
        self._jink: tuple[float, float] | None = None  # this break's (sideways, vertical) offset, m

    def reset(self, rng: np.random.Generator, start: np.ndarray, observer_start: np.ndarray) -> None:
        super().reset(rng, start, observer_start)
        self._jink = None

    def update(self, t: float, drone: Drone, target: DroneState, observer: DroneState) -> None:
        pos, obs = np.asarray(target.position), np.asarray(observer.position)
        away = pos - obs
        dist = float(np.linalg.norm(away))
        if dist >= self.trigger:
            self._jink = None  # the break is over; the next one draws its own
        if dist < self.trigger and dist > 1e-6:
            if self._jink is None:  # drawn per step, the offsets averaged out to a straight escape
                self._jink = (float(self.rng.uniform(-15.0, 15.0)), float(self.rng.uniform(-8.0, 8.0)))
            side = np.array([-away[1], away[0], 0.0]) / max(math.hypot(away[0], away[1]), 1e-6)
            jink = side * self._jink[0] + np.array([0.0, 0.0, self._jink[1]])
            wx, wy, wz = (pos + away / dist * 40.0 + jink).tolist()
            floor = self.clearance(wx, wy) if self.clearance is not None else 0.0
            self.waypoint = (wx, wy, max(wz, floor + MIN_ALTITUDE + 5.0))
        super().update(t, drone, target, observer)
        drone.command_position(*self.waypoint, speed=drone.spec.max_speed if dist < self.trigger else self.speed)


class ApproachRetreat:
    """The published flight-test pattern (SPEC §6): along the observer's line of sight the
    target hovers at 20, 35, 45, 60, 70 and 100 m, ``hold`` s each, then comes back."""

    STOPS = (20.0, 35.0, 45.0, 60.0, 70.0, 100.0)

    def __init__(self, speed: float, hold: float = 6.0):
        self.speed = speed
        self.hold = hold

    def reset(self, rng: np.random.Generator, start: np.ndarray, observer_start: np.ndarray) -> None:
        los = start - observer_start
        los[2] = 0.0
        self.axis = los / max(float(np.linalg.norm(los)), 1e-6)
        self.origin = observer_start.copy()
        self.altitude = float(start[2])
        stops = list(self.STOPS) + list(reversed(self.STOPS[:-1]))
        self.stops = stops
        self.leg = 0
        self.arrived_at: float | None = None

    def update(self, t: float, drone: Drone, target: DroneState, observer: DroneState) -> None:
        goal = self.origin + self.axis * self.stops[self.leg]
        goal[2] = self.altitude
        if float(np.linalg.norm(goal - np.asarray(target.position))) < 1.0:
            if self.arrived_at is None:
                self.arrived_at = t
            elif t - self.arrived_at >= self.hold and self.leg < len(self.stops) - 1:
                self.leg += 1
                self.arrived_at = None
        drone.command_position(*goal, speed=self.speed)


class OffsetHolds:
    """Flight-test offsets (SPEC §6): from its start the target flies to each offset in turn and
    hovers there ``hold`` s. Offsets are (along the line of sight, to its left, up) in metres,
    the line of sight being horizontal from the observer's start to the target's start."""

    def __init__(self, speed: float, offsets: tuple[tuple[float, float, float], ...], hold: float = 5.0,
                 reach: float = 0.7):
        self.speed = speed
        self.offsets = offsets
        self.hold = hold
        self.reach = reach

    def reset(self, rng: np.random.Generator, start: np.ndarray, observer_start: np.ndarray) -> None:
        los = start - observer_start
        los[2] = 0.0
        fwd = los / max(float(np.linalg.norm(los)), 1e-6)
        self.frame = np.stack([fwd, np.array([-fwd[1], fwd[0], 0.0]), np.array([0.0, 0.0, 1.0])])
        self.start = start.copy()
        self.leg = 0
        self.arrived_at: float | None = None

    def goal(self) -> np.ndarray:
        """World position of the current leg's offset."""
        goal = self.start + np.asarray(self.offsets[self.leg], dtype=float) @ self.frame
        goal[2] = max(float(goal[2]), MIN_ALTITUDE)
        return goal

    def update(self, t: float, drone: Drone, target: DroneState, observer: DroneState) -> None:
        goal = self.goal()
        if float(np.linalg.norm(goal - np.asarray(target.position))) < self.reach:
            if self.arrived_at is None:
                self.arrived_at = t
            elif t - self.arrived_at >= self.hold and self.leg < len(self.offsets) - 1:
                self.leg += 1
                self.arrived_at = None
                goal = self.goal()
        drone.command_position(*goal, speed=self.speed)


class TurnInPlace:
    """Hover at the start and turn on the spot (SPEC §6: changes its look): ``turns`` full turns at
    ``yaw_rate`` rad/s after a ``settle`` s hover, then hover again."""

    def __init__(self, yaw_rate: float = math.radians(30.0), turns: float = 1.0, settle: float = 2.0):
        self.yaw_rate = yaw_rate
        self.turns = turns
        self.settle = settle

    def reset(self, rng: np.random.Generator, start: np.ndarray, observer_start: np.ndarray) -> None:
        self.hold = start.copy()
        self.t0: float | None = None
        self.yaw0 = 0.0

    def update(self, t: float, drone: Drone, target: DroneState, observer: DroneState) -> None:
        if self.t0 is None:
            qx, qy, qz, qw = target.quaternion
            self.yaw0 = math.atan2(2 * (qx * qy + qw * qz), 1 - 2 * (qy * qy + qz * qz))
            self.t0 = t
        turn = min(max(t - self.t0 - self.settle, 0.0) * self.yaw_rate, 2 * math.pi * self.turns)
        yaw = (self.yaw0 + turn + math.pi) % (2 * math.pi) - math.pi
        drone.command_position(*self.hold, yaw=yaw)


class FollowPath:
    """Fly along a drawn path (a ``flight_plan.txt`` curve, world frame) at ``speed`` m/s, then hover
    at its end. The drone heads for the first point of the path more than a look-ahead distance away
    (``reach`` m, or farther where its position loop needs that to reach ``speed``), so dense and
    sparse drawings fly alike and corners are cut by up to that distance; heights are kept at least
    ``MIN_ALTITUDE`` above ``clearance(x, y)``."""

    def __init__(self, points: np.ndarray, speed: float, reach: float = 4.0, clearance: Clearance | None = None):
        pts = np.asarray(points, dtype=float)
        ground = np.array([clearance(float(x), float(y)) for x, y in pts[:, :2]]) if clearance is not None else 0.0
        self.points = np.column_stack([pts[:, :2], np.maximum(pts[:, 2], ground + MIN_ALTITUDE)])
        self.speed = speed
        self.reach = reach

    def reset(self, rng: np.random.Generator, start: np.ndarray, observer_start: np.ndarray) -> None:
        self.index = 0

    @property
    def finished(self) -> bool:
        """Whether the drone is heading for (or holding at) the path's last point."""
        return self.index == len(self.points) - 1

    def update(self, t: float, drone: Drone, target: DroneState, observer: DroneState) -> None:
        pos = np.asarray(target.position)
        # the position loop's velocity is gain x distance: look far enough ahead to fly at speed
        ahead = max(self.reach, 1.25 * self.speed / drone.controller.gains.pos_p)
        while self.index < len(self.points) - 1 and np.linalg.norm(self.points[self.index] - pos) < ahead:
            self.index += 1
        wx, wy, wz = self.points[self.index].tolist()
        x, y, _ = target.position
        yaw = math.atan2(wy - y, wx - x) if math.hypot(wx - x, wy - y) > 1.0 else None
        drone.command_position(wx, wy, wz, yaw=yaw, speed=self.speed)


UP_DOWN = ((0.0, 0.0, 10.0), (0.0, 0.0, 0.0), (0.0, 0.0, -10.0), (0.0, 0.0, 0.0))
LEFT_RIGHT = ((0.0, 10.0, 0.0), (0.0, 0.0, 0.0), (0.0, -10.0, 0.0), (0.0, 0.0, 0.0))


def make_behaviour(name: str, speed: float, clearance: Clearance | None = None) -> Behaviour:
    """The behaviour called ``name`` ("hover", "waypoints", "evasive", "approach_retreat", "up_down",
    "left_right", "turn_in_place"); ``clearance(x, y)`` keeps free-flying targets above obstacles."""
    if name == "hover":
        return Hover()
    if name == "waypoints":
        return RandomWaypoints(speed, clearance=clearance)
    if name == "evasive":
        return Evasive(speed, clearance=clearance)
    if name == "approach_retreat":
        return ApproachRetreat(speed)
    if name == "up_down":
        return OffsetHolds(min(speed, 3.0), UP_DOWN)
    if name == "left_right":
        return OffsetHolds(min(speed, 3.0), LEFT_RIGHT)
    if name == "turn_in_place":
        return TurnInPlace()
    raise ValueError(f"behaviour: {name!r} is not allowed; choose one of "
                     "['hover', 'waypoints', 'evasive', 'approach_retreat', 'up_down', 'left_right', "
                     "'turn_in_place']")
