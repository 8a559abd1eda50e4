"""Target behaviours on their own, with stand-ins for the drone and its state."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from cuav_env.scenarios.behaviours import Evasive


class _Drone:
    spec = SimpleNamespace(max_speed=18.0)

    def __init__(self) -> None:
        self.commands: list[tuple[float, float, float]] = []

    def command_position(self, x: float, y: float, z: float, yaw: float | None = None, speed: float = 0.0) -> None:
        self.commands.append((x, y, z))


def test_an_evasive_break_keeps_one_jink_until_it_is_over():
    b = Evasive(6.0)
    b.reset(np.random.default_rng(0), np.array([0.0, 0.0, 30.0]), np.array([-50.0, 0.0, 30.0]))
    drone, target = _Drone(), SimpleNamespace(position=(0.0, 0.0, 30.0))
    near, far = SimpleNamespace(position=(-20.0, 0.0, 30.0)), SimpleNamespace(position=(-60.0, 0.0, 30.0))
    for _ in range(5):  # the observer 20 m behind: breaking away east, jinking north/south and up/down
        b.update(0.0, drone, target, near)
    first = drone.commands[-5:]
    assert len(set(first)) == 1 and first[0][0] == 40.0 and first[0][1] != 0.0  # one offset, not one per step
    b.update(0.0, drone, target, far)  # the break ends ...
    for _ in range(3):  # ... and the next one draws its own
        b.update(0.0, drone, target, near)
    assert drone.commands[-1] != first[0] and len(set(drone.commands[-3:])) == 1
