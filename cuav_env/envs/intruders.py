"""Other intruders: drones flying in the target's world that every sensor sees but the observer is not
sent after (``EnvConfig.other_targets``; SPEC §6's scenarios with several targets, §7's multi-target
association).

Each flies its own copy of the scenario's behaviour from its own start (or its flight-plan curve),
through the same dynamics as the target. Their starts and manoeuvres draw from a stream of their own
(``np_random.spawn``), so the target's start and manoeuvres on a seed are those of the same seed
without them.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from cuav_env.config import EnvConfig, TargetConfig
from cuav_env.drones.catalog import get_spec
from cuav_env.drones.drone import Drone, DroneState
from cuav_env.drones.payload import Payload
from cuav_env.estimation import other_target_id
from cuav_env.scenarios.behaviours import Behaviour, FollowPath, make_behaviour
from cuav_env.scenarios.flight_plan import read_flight_plan
from cuav_env.scenarios.presets import ScenarioPreset, path_start, sample_target_start
from cuav_env.world import World

MIN_SEPARATION_M = 20.0
"""A drawn start is redrawn (up to ``START_TRIES`` times, then the draw farthest from the rest is kept) while it
is closer than this to the observer, the target or an earlier intruder."""
START_TRIES = 50


def payload_of(tc: TargetConfig) -> Payload:
    """The payload a target config describes."""
    return Payload(kind=tc.payload, color=tc.payload_color, size=tc.payload_size, mass=tc.payload_mass,
                   tether_length=tc.tether_length)


def behaviour_of(tc: TargetConfig, scenario_behaviour: str, clearance: Callable[[float, float], float]
                 ) -> Behaviour:
    """A target's behaviour: its flight-plan curve when it has one, else the scenario's."""
    if tc.flight_plan is not None:
        return FollowPath(read_flight_plan(tc.flight_plan).curve(tc.flight_plan_curve), tc.speed,
                          clearance=clearance)
    return make_behaviour(scenario_behaviour, tc.speed, clearance=clearance)


@dataclass
class Intruder:
    """One other intruder of a stage: its drone (with its payload), behaviour and truth id."""

    drone: Drone
    behaviour: Behaviour
    truth_id: int

    @property
    def model(self) -> str:
        """The intruder's drone type."""
        return self.drone.spec.name


def build_intruders(cfg: EnvConfig, world: World, scenario_behaviour: str) -> tuple[Intruder, ...]:
    """The other targets of ``cfg`` built in ``world`` (once per world), parked apart until the first reset."""
    out = []
    for k, tc in enumerate(cfg.other_targets):
        drone = world.add_drone(get_spec(tc.model), payload_of(tc), position=(30.0, 10.0 * (k + 1), 30.0))
        out.append(Intruder(drone, behaviour_of(tc, scenario_behaviour, world.clearance), other_target_id(k)))
    return tuple(out)


def place_intruders(intruders: Sequence[Intruder], preset: ScenarioPreset, rng: np.random.Generator,
                    observer_start: np.ndarray, observer_yaw: float, target_start: np.ndarray,
                    lift: Callable[[np.ndarray], np.ndarray], clearance: Callable[[float, float], float],
                    also_taken: Sequence[np.ndarray] = ()) -> None:
    """Reset each intruder for a new episode: a drawn path's first point, or a start drawn from ``preset``
    as the target's is (from the observer at ``observer_start`` facing ``observer_yaw``), redrawn while
    closer than ``MIN_SEPARATION_M`` to the observer, the target, an earlier intruder or one of ``also_taken``
    (other drones' starts; a preset too small for that many keeps each one's farthest draw)."""
    observer = np.asarray(observer_start, dtype=float)
    taken = [observer, np.asarray(target_start, dtype=float), *(np.asarray(q, dtype=float) for q in also_taken)]
    for it in intruders:
        if isinstance(it.behaviour, FollowPath):
            _, _, pos, yaw = path_start(it.behaviour.points, clearance)
        else:
            best = None
            for _ in range(START_TRIES):
                drawn, yaw = sample_target_start(preset, rng, observer, observer_yaw)
                pos = lift(drawn)
                gap = min(float(np.linalg.norm(pos - q)) for q in taken)
                if best is None or gap > best[0]:
                    best = (gap, pos, yaw)
                if gap >= MIN_SEPARATION_M:
                    break
            assert best is not None
            _, pos, yaw = best
        pos = np.asarray(pos, dtype=float)
        taken.append(pos)
        it.drone.reset(tuple(pos), yaw)
        it.behaviour.reset(rng, pos, observer)


def fly_intruders(intruders: Sequence[Intruder], t: float, states: Sequence[DroneState], observer: DroneState
                  ) -> None:
    """One control step of each intruder's behaviour (``states``: their states at the last step)."""
    for it, state in zip(intruders, states, strict=True):
        it.behaviour.update(t, it.drone, state, observer)
