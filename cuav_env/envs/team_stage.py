"""A team's stage and seats: one world with every pair's drones and cameras (:class:`TeamStage`, built once per
world), and what each observer remembers between steps (:class:`Seat`)."""

from __future__ import annotations

from dataclasses import dataclass, field

from cuav_env.drones.catalog import get_spec
from cuav_env.drones.drone import Drone
from cuav_env.envs.intruders import Intruder, payload_of
from cuav_env.envs.onboard import Action
from cuav_env.envs.stage import Stage, build_stage
from cuav_env.estimation import Estimate, Estimator
from cuav_env.scenarios.behaviours import Behaviour
from cuav_env.sensors.camera import Camera, CameraPose
from cuav_env.sensors.ground_camera import GroundCamera, GroundFrame
from cuav_env.sensors.shared_radar import SharedRadar
from cuav_env.team_config import TeamConfig
from cuav_env.truth import Truth


@dataclass
class TeamStage:
    """One world with every pair's drones and every observer's camera (built once per world)."""

    stage: Stage
    observers: tuple[Drone, ...]
    cameras: tuple[Camera, ...]
    targets: tuple[Drone, ...]
    behaviours: tuple[Behaviour, ...]
    others: tuple[tuple[tuple[str, Drone], ...], ...] = field(init=False)
    """``others[i]``: observer ``i``'s other intruders with their names, the other targets in order, then the
    intruders; their order is observer ``i``'s truth ids (``other_target_id(k)``) and its estimator's ``others``."""
    bodies: tuple[tuple[tuple[str, Drone], ...], ...] = field(init=False)
    """``bodies[i]``: every drone observer ``i`` can fly into, with its name: its target, its others, the other
    observers."""
    seen: tuple[tuple[Drone, ...], ...] = field(init=False)
    """``seen[i]``: observer ``i``'s target, then its other intruders (its truth ids' order)."""

    def __post_init__(self) -> None:
        n = len(self.targets)
        self.others = tuple((*((f"target_{k}", d) for k, d in enumerate(self.targets) if k != i),
                             *((f"intruder_{k}", it.drone) for k, it in enumerate(self.intruders)))
                            for i in range(n))
        self.bodies = tuple(((f"target_{i}", self.targets[i]), *self.others[i],
                             *((f"observer_{k}", o) for k, o in enumerate(self.observers) if k != i))
                            for i in range(n))
        self.seen = tuple((self.targets[i], *(d for _, d in self.others[i])) for i in range(n))
        self._drones = (*self.observers, *self.targets, *(it.drone for it in self.intruders))

    @property
    def intruders(self) -> tuple[Intruder, ...]:
        """The drones nobody is sent after (``env.other_targets``): the stage's intruders after the targets."""
        return self.stage.intruders[len(self.targets) - 1:]

    @property
    def ground_camera(self) -> GroundCamera | None:
        """The one ground pan-tilt camera (``env.ground_camera``), or None."""
        return self.stage.ground_camera

    def seen_by(self, i: int) -> tuple[Drone, ...]:
        """Observer ``i``'s target, then its other intruders (its truth ids' order): ``seen[i]``."""
        return self.seen[i]

    @property
    def drones(self) -> tuple[Drone, ...]:
        """Every drone of the world: observers, targets, intruders (built once)."""
        return self._drones

    def close(self) -> None:
        self.stage.close()


def build_team_stage(cfg: TeamConfig, world_name: str) -> TeamStage:
    """The world ``world_name`` with target 0 as its target, the other targets and ``env.other_targets`` as its
    intruders, and one observer and camera per target."""
    stage = build_stage(cfg.world_config(), world_name, payload_of(cfg.targets[0]))
    world, env = stage.world, cfg.env
    observers, cameras = [stage.observer], [stage.camera]
    for i in range(1, cfg.pairs):
        observers.append(world.add_drone(get_spec(env.observer.model), position=(0.0, -10.0 * i, 30.0)))
        cameras.append(Camera(world.client, env.camera))
        world.attach(cameras[-1])
    paired = stage.intruders[:cfg.pairs - 1]
    return TeamStage(stage, tuple(observers), tuple(cameras), (stage.target, *(it.drone for it in paired)),
                     (stage.behaviour, *(it.behaviour for it in paired)))


@dataclass
class Seat:
    """What one observer remembers between steps."""

    estimator: Estimator
    prev_action: Action = (0.0, 0.0, 0.0, 0.0)
    last_uv: tuple[float, float] | None = None
    blur_px: tuple[float, float] = (0.0, 0.0)
    last_seen_t: float = 0.0
    done: bool = False  # crashed, lost or truncated: a crash is charged once because it ends the observer's run
    truth: Truth | None = None
    others: tuple[Truth, ...] = field(default_factory=tuple)  # the other targets, then the intruders
    cam_pose: CameraPose | None = None
    estimate: Estimate | None = None
    ground_frame: GroundFrame | None = None  # the ground camera's latest frame given to its pipeline


def share_radar(estimators: list[Estimator]) -> SharedRadar | None:
    """Make the estimators' radars one (the first's, :class:`SharedRadar`); None when they have none (oracle
    mode, ``radar=None``)."""
    radar = getattr(estimators[0], "radar", None)
    if radar is None:
        return None
    shared = SharedRadar(radar)
    for estimator in estimators:
        estimator.radar = shared.reader()  # type: ignore[attr-defined]
    return shared
