"""A stage: one world with its drones, the targets' behaviours, the onboard camera and the ground camera.

The env keeps one stage per world it has used; a reset picks the episode's world (a seeded
choice when ``world`` is a list) and only moves that stage's bodies: nothing is rebuilt.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import pybullet as p

from cuav_env.config import EnvConfig
from cuav_env.drones.catalog import get_spec
from cuav_env.drones.drone import Drone
from cuav_env.drones.payload import Payload
from cuav_env.envs.intruders import Intruder, behaviour_of, build_intruders
from cuav_env.scenarios.behaviours import Behaviour
from cuav_env.scenarios.presets import SCENARIOS
from cuav_env.sensors.camera import Camera
from cuav_env.sensors.ground_camera import GroundCamera
from cuav_env.world import World


@dataclass
class Stage:
    """World, observer, target, target behaviour, camera, (optional) ground camera and other intruders of one
    world name."""

    name: str
    world: World
    observer: Drone
    target: Drone
    behaviour: Behaviour
    camera: Camera
    ground_camera: GroundCamera | None = None
    intruders: tuple[Intruder, ...] = ()

    def close(self) -> None:
        self.world.close()


class ClosesStages:
    """``close()`` and ``__del__`` for an env that keeps one stage per world it has used in ``self._stages``."""

    _stages: dict[str, Any]
    _closed: bool

    def close(self) -> None:
        for stage in self._stages.values():
            stage.close()
        self._stages.clear()
        self._closed = True

    def __del__(self) -> None:
        try:
            self.close()
        except (AttributeError, p.error):
            pass


def build_stage(cfg: EnvConfig, world_name: str, payload: Payload) -> Stage:
    """Build the world ``world_name`` once, with the observer, the targets and the cameras."""
    control_every = round(cfg.physics_hz / cfg.attitude_hz)
    world = World(cfg.physics_hz, control_every=control_every, outer_every=2 * control_every, world=world_name)
    observer = world.add_drone(get_spec(cfg.observer.model), position=(0.0, 0.0, 30.0))
    target = world.add_drone(get_spec(cfg.target.model), payload, position=(30.0, 0.0, 30.0))
    scenario_behaviour = SCENARIOS[cfg.scenario].behaviour
    behaviour = behaviour_of(cfg.target, scenario_behaviour, world.clearance)  # a drawn path replaces the scenario's
    intruders = build_intruders(cfg, world, scenario_behaviour)
    camera = Camera(world.client, cfg.camera)
    world.attach(camera)
    ground = None
    if cfg.ground_camera is not None:
        ground = GroundCamera(world.client, cfg.ground_camera, world.lift(cfg.ground_camera.position))
        world.attach(ground.camera)
    return Stage(world_name, world, observer, target, behaviour, camera, ground, intruders)
