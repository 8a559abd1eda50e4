"""``TeamPursuitEnv``: one observer per target in one airspace, as a PettingZoo ``ParallelEnv``.

SPEC §6's S1 (two observers, two targets; hovering observers are a policy, :class:`HoverAndWatch`),
S3 (two observer/target pairs) and S4 (five). Observer ``observer_i`` is sent after ``targets[i]``; all
drones fly in one world through the same dynamics, every camera sees every drone, and each observer's
own sensors and perception pipeline (:func:`~cuav_env.estimators.make_estimator`, one per observer) take the
other targets as other intruders, with the operator's designation of its own target at each reset
(``env.designate_target``). Each observer's observation, action, reward and ``info`` are those of
:class:`~cuav_env.envs.pursuit.PursuitEnv` (the same functions, :mod:`cuav_env.envs.onboard`).

What is shared and what is not: the weather and lighting are drawn once per episode, and the ground radar
is one radar whose every scan all observers' pipelines read (:mod:`cuav_env.sensors.shared_radar`), and
``env.ground_camera`` is one pan-tilt camera whose every frame they all read, its head following pair
``ground_camera_follows`` (:mod:`cuav_env.envs.team_ground`); each observer's onboard detector and
navigation sensors draw their own noise. With ``share_detections`` each pipeline also fuses the other
observers' camera measurements over a datalink (``datalink``: by default ideal, one step late;
:mod:`cuav_env.envs.team_links`); tracks are never shared. The
detector model reports the targets and intruders, not the other observers: they are the operator's own
fleet, whose positions it knows (they are in the pixels and can hide a target). An observer that has crashed
or lost its target is done; its drone is commanded to hover for the rest of the episode (its
:meth:`truth` and :meth:`estimate`, and its tile in :meth:`render`, stay those of the step it was done at).
``env.other_targets`` react to observer 0 (the evasive behaviour flees it) and start drawn around it, clear
of every pair's start.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding
from pettingzoo import ParallelEnv

from cuav_env.config import EnvConfig
from cuav_env.drones.drone import Drone, DroneState
from cuav_env.envs.conditions import draw_conditions
from cuav_env.envs.intruders import fly_intruders, payload_of, place_intruders
from cuav_env.envs.keep_clear import keep_clear
from cuav_env.envs.onboard import (
    Action,
    collided_with,
    crash_reason,
    image_motion,
    observation,
    observation_vector,
    step_reward,
)
from cuav_env.envs.spaces import action_space, action_to_setpoint, observation_space, parse_action
from cuav_env.envs.stage import ClosesStages
from cuav_env.envs.team_ground import least_seen_pair, shared_ground_frames
from cuav_env.envs.team_links import Datalink, relay_camera_measurements
from cuav_env.envs.team_stage import Seat, TeamStage, build_team_stage, share_radar
from cuav_env.envs.team_starts import draw_pair_starts
from cuav_env.envs.views import draw_overlay, labelled, tile_two_across
from cuav_env.estimation import Estimate, other_target_id
from cuav_env.estimators import make_estimator
from cuav_env.scenarios.presets import SCENARIOS
from cuav_env.sensing import SensorEstimator
from cuav_env.sensors.camera import ImageEffects
from cuav_env.sensors.ground_camera import GroundFrame
from cuav_env.team_config import LEAST_SEEN, TeamConfig
from cuav_env.truth import Truth, compute_truth


class TeamPursuitEnv(ClosesStages, ParallelEnv):
    """Observer/target pairs in one world. Keyword arguments are the fields of
    :class:`~cuav_env.team_config.TeamConfig` (``env`` a mapping of :class:`EnvConfig` fields)."""

    metadata = {"name": "cuav_team_pursuit_v0", "render_modes": ["rgb_array"], "render_fps": 30,
                "is_parallelizable": True}

    def __init__(self, config: TeamConfig | None = None, **kwargs: Any):
        if config is not None and kwargs:
            raise ValueError("TeamPursuitEnv: pass either config or keyword arguments, not both")
        self.config = config if config is not None else TeamConfig.from_dict(kwargs)
        cfg, env = self.config, self.config.env
        self.render_mode = env.render_mode
        self.metadata = {**self.metadata, "render_fps": env.control_hz}
        self.possible_agents = [f"observer_{i}" for i in range(cfg.pairs)]
        self.agents: list[str] = []
        self._observation_space = observation_space(env.obs_mode, env.image_size, env.crop_size)
        self._action_space = action_space()
        self.observation_spaces = dict.fromkeys(self.possible_agents, self._observation_space)
        self.action_spaces = dict.fromkeys(self.possible_agents, self._action_space)
        self.scenario = SCENARIOS[env.scenario]
        self.control_dt = 1.0 / env.control_hz
        self._observer_configs: tuple[EnvConfig, ...] = tuple(cfg.observer_config(i) for i in range(cfg.pairs))
        self._stages: dict[str, TeamStage] = {}
        self._closed = False
        self.np_random, _ = seeding.np_random(None)
        self._use_stage(env.world[0])
        self._max_yaw_rate = math.radians(self.team.observers[0].spec.max_yaw_rate_deg)
        self.seats = [Seat(make_estimator(c, payload_of(c.target).loaded)) for c in self._observer_configs]
        self.radar = share_radar([seat.estimator for seat in self.seats])
        self.datalink = Datalink(cfg.datalink)
        """The link of ``share_detections``; ``datalink.counts`` are the episode's messages."""
        self._steps = 0
        self.followed: int = 0
        """The pair whose belief the ground camera's head turned towards at the latest step (``ground_camera_follows``
        until that observer is done, or the one ``'least_seen'`` picked); ``info["ground_camera"]`` names it, with
        ``pointing`` False while it has no belief to point at (the head holds still). That step's frame, if any,
        was taken before the turn."""
        self._pointing = False

    def observation_space(self, agent: str) -> gym.Space:
        return self._observation_space

    def action_space(self, agent: str) -> gym.Space:
        return self._action_space

    def _use_stage(self, name: str) -> None:
        if name not in self._stages:
            self._stages[name] = build_team_stage(self.config, name)
        self.team = self._stages[name]
        self.world = self.team.stage.world

    # ---------------------------------------------------------------------------------
    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[dict[str, Any], dict[str, dict[str, Any]]]:
        """Start an episode: draw the world, the conditions and every pair's start from ``seed``. ``options`` are
        not taken (a warning names any given: PettingZoo's API test passes some); starts are drawn."""
        if self._closed:
            raise ValueError("reset: this env was closed; make a new one to run more episodes")
        if options:
            gym.logger.warn(f"TeamPursuitEnv.reset: options {sorted(options)} ignored; it takes none")
        if seed is not None:
            self.np_random, _ = seeding.np_random(seed)
        env, rng = self.config.env, self.np_random
        self._use_stage(env.world[int(rng.integers(len(env.world)))] if len(env.world) > 1 else env.world[0])
        team, world = self.team, self.world
        self.conditions = draw_conditions(env.weather, env.sensor, rng, env.shadows)
        for camera in team.cameras:
            camera.sky, camera.lighting = self.conditions.sky, self.conditions.lighting
        starts = draw_pair_starts(self.scenario, rng, team.behaviours, env.observer.start_altitude,
                                  self.config.spacing_m, self.config.spread_m, world.lift, world.clearance)
        # pair 0 draws from the env's stream, as the single-observer env does; every further pair (its target's
        # manoeuvres, its observer's sensors) from a stream of its own, so one pair's draws never shift another's
        streams = [rng, *rng.spawn(len(starts) - 1)]
        world.reset_time()
        for s, observer, target, behaviour, stream in zip(starts, team.observers, team.targets, team.behaviours,
                                                          streams, strict=True):
            observer.reset(tuple(s.observer), s.observer_yaw)
            target.reset(tuple(s.target), s.target_yaw)
            behaviour.reset(stream, s.target, s.observer)
        if team.ground_camera is not None:  # its own stream, drawn where PursuitEnv draws it
            team.ground_camera.camera.sky = self.conditions.sky
            team.ground_camera.camera.lighting = self.conditions.lighting
            team.ground_camera.reset(rng.spawn(1)[0])
        if team.intruders:
            taken = [q for s in starts[1:] for q in (s.observer, s.target)]
            place_intruders(team.intruders, self.scenario, rng.spawn(1)[0], starts[0].observer,
                            starts[0].observer_yaw, starts[0].target, world.lift, world.clearance, also_taken=taken)
        self.agents = list(self.possible_agents)
        self._steps = 0
        if self.radar is not None:  # one radar, whichever observer reads it first: a stream of its own in a team
            # (the single env's stream for a team of one, which then draws as PursuitEnv does)
            self.radar.new_episode(rng if len(starts) == 1 else rng.spawn(1)[0])
        # the link's losses: a stream of their own, spawned only when it can lose (so an ideal link changes no draw)
        self.datalink.reset(rng.spawn(1)[0] if self.config.datalink.loss_probability > 0 else None)
        for seat in self.seats:
            seat.prev_action, seat.last_uv, seat.last_seen_t, seat.done = (0.0, 0.0, 0.0, 0.0), None, 0.0, False
            seat.ground_frame = None
        follows = self.config.ground_camera_follows
        self.followed = 0 if follows == LEAST_SEEN else follows
        self._pointing = False
        self._read_states()
        for i, (seat, stream) in enumerate(zip(self.seats, streams, strict=True)):
            seat.estimator.reset(stream, self._observe(i))
        live = range(len(self.seats))
        self._estimate_all(live)
        observations = {self.possible_agents[i]: self._observation(i) for i in live}
        infos = {self.possible_agents[i]: self._info(i, {}, None, None) for i in live}
        return observations, infos

    def step(self, actions: dict[str, Any]
             ) -> tuple[dict[str, Any], dict[str, float], dict[str, bool], dict[str, bool], dict[str, dict]]:
        """Advance every drone one control step; ``actions`` holds one action per live agent."""
        if self._closed:
            raise ValueError("step: this env was closed; make a new one to run more episodes")
        if not self.agents:
            raise ValueError("step: every observer is done; call reset()")
        unknown = set(actions) - set(self.agents)
        missing = set(self.agents) - set(actions)
        if unknown or missing:
            raise ValueError(f"step actions: {sorted(unknown)} not allowed, {sorted(missing)} missing; give one "
                             f"action for each live agent {self.agents}")
        team, env = self.team, self.config.env
        acts: dict[int, Action] = {}
        for i, agent in enumerate(self.possible_agents):  # every action checked before any drone moves
            if not self.seats[i].done:
                try:
                    acts[i] = parse_action(actions[agent])
                except ValueError as err:
                    raise ValueError(f"actions[{agent!r}]: {str(err).removeprefix('action: ')}") from None
        believed = []  # where each observer believes it is and the other drones it knows of (a done one: when done)
        if env.keep_clear_m is not None:
            believed = [seat.estimator.known_drones(seat.truth.t) for seat in self.seats]  # type: ignore[union-attr]
        for i, (seat, observer) in enumerate(zip(self.seats, team.observers, strict=True)):
            assert seat.truth is not None
            if seat.done:
                observer.command_velocity(0.0, 0.0, 0.0, 0.0)
                continue
            spec = observer.spec
            vx, vy, vz, yaw_rate = action_to_setpoint(acts[i], seat.truth.observer_yaw, spec.max_speed, spec.max_climb,
                                                      spec.max_descent, self._max_yaw_rate)
            if believed:  # its pipeline's other drones, and the fleet: where each other observer believes it is
                own, others = believed[i]
                fleet = [b[0] for k, b in enumerate(believed) if k != i and b[0] is not None]
                vx, vy, vz = keep_clear((vx, vy, vz), own, [*others, *fleet], env.keep_clear_m, spec.max_speed,
                                        spec.max_climb, spec.max_descent)
            observer.command_velocity(vx, vy, vz, yaw_rate)
        t, states = self.world.time, self._states  # read at the end of the last step (or at reset)
        for target, behaviour, observer in zip(team.targets, team.behaviours, team.observers, strict=True):
            behaviour.update(t, target, states[target], states[observer])  # each reacts to its own observer
        fly_intruders(team.intruders, t, [states[it.drone] for it in team.intruders], states[team.observers[0]])
        self.world.step(env.substeps)
        self._steps += 1
        self._read_states()
        out: tuple[dict, dict, dict, dict, dict] = ({}, {}, {}, {}, {})
        truncated = self._steps >= self.config.max_steps
        scored = {}
        for i in acts:
            seat = self.seats[i]
            truth = self._observe(i)
            crashed, hit = self._crash_reason(i)
            reward, terms, _ = step_reward(env.reward, team.cameras[i].intrinsics, truth, acts[i], seat.prev_action,
                                           crashed, crash_charged=False)
            seat.prev_action = acts[i]
            scored[i] = (reward, terms, crashed, hit)
        self._estimate_all(acts)
        for i, (reward, terms, crashed, hit) in scored.items():
            seat, agent = self.seats[i], self.possible_agents[i]
            assert seat.estimate is not None
            lost = env.lost_timeout_s is not None and seat.estimate.t - seat.last_seen_t >= env.lost_timeout_s
            info = self._info(i, terms, crashed, hit)
            info["lost"] = lost
            seat.done = crashed is not None or lost or truncated
            for d, value in zip(out, (self._observation(i), reward, crashed is not None or lost, truncated, info),
                                strict=True):
                d[agent] = value
        for i in acts:
            if self.seats[i].done:
                self.agents.remove(self.possible_agents[i])
        return out

    # ---------------------------------------------------------------------------------
    def _read_states(self) -> None:
        """Every drone's state now, read once for every observer's truth and crash check."""
        self._states: dict[Drone, DroneState] = {d: d.read_state() for d in self.team.drones}

    def _observe(self, i: int) -> Truth:
        """Observer ``i``'s truth of its target and of every other target and intruder, through its camera."""
        team, seat, env, states = self.team, self.seats[i], self.config.env, self._states
        observer = states[team.observers[i]]
        camera = team.cameras[i]
        pose = camera.pose(observer.position, observer.quaternion)
        target = states[team.targets[i]]
        seat.blur_px, seat.last_uv = image_motion(camera, pose, target.position, seat.last_uv,
                                                  env.camera.exposure_s * env.control_hz)
        exact = env.perception != "oracle"
        hide = self.world.hidden if exact else None
        t = self.world.time
        seat.truth = compute_truth(t, camera, pose, observer, team.targets[i], target, exact=exact, hide=hide)
        seat.others = tuple(compute_truth(t, camera, pose, observer, d, states[d], exact=exact, hide=hide)
                            for _, d in team.others[i])
        seat.cam_pose = pose
        return seat.truth

    def _crash_reason(self, i: int) -> tuple[str | None, str | None]:
        """Why observer ``i`` crashed (None: it did not) and the name of the drone it flew into (a collision)."""
        truth = self.seats[i].truth
        assert truth is not None
        named, observer = self.team.bodies[i], truth.observer
        bodies = [(d.spec.span, self._states[d]) for _, d in named]
        span = self.team.observers[i].spec.span
        reason = crash_reason(self.world, span, observer, bodies)
        k = collided_with(span, observer, bodies) if reason == "collision" else None
        return reason, (named[k][0] if k is not None else None)

    def _estimate_all(self, live: Iterable[int]) -> None:
        """Run the pipelines of the ``live`` observers on this step's sensors (a ground-camera frame, when due,
        is one draw for all), share their camera measurements (``share_detections``), then turn the ground
        camera's head towards the followed pair's belief."""
        live = list(live)
        frames = self._ground_frames()
        for seat, frame in zip(self.seats, frames, strict=True):
            if frame is not None:  # a done observer's too: render() shows the followed pair's latest frame
                seat.ground_frame = frame
        for i in live:
            seat = self.seats[i]
            assert seat.truth is not None and seat.cam_pose is not None
            seat.estimate = seat.estimator.update(seat.truth, self.team.cameras[i], seat.cam_pose, self._effects(i),
                                                  ground=frames[i], others=seat.others)
            if seat.estimate.in_view:
                seat.last_seen_t = seat.estimate.t
        self._share(live)
        self._point_ground_camera(live)

    def _point_ground_camera(self, live: list[int]) -> None:
        gc = self.team.ground_camera
        if gc is None:
            return
        # a pair the head may follow: live (a done pair's belief is not updated) and with a belief to point at
        followable = {i: self.seats[i] for i in live if self.seats[i].estimate is not None
                      and self.seats[i].estimate.has_track and self.seats[i].estimate.position_world is not None}
        # 'least_seen' picks every step; a fixed pair keeps the head until its observer is done, then the pair that
        # has lacked its target longest takes it (as 'least_seen')
        if self.config.ground_camera_follows == LEAST_SEEN or self.seats[self.followed].done:
            self.followed = least_seen_pair(self.followed, {i: self.world.time - seat.last_seen_t
                                                            for i, seat in followable.items()})
        self._pointing = self.followed in followable  # else the head holds still
        if self._pointing:
            gc.point_at(np.asarray(followable[self.followed].estimate.position_world), self.control_dt)

    def _share(self, live: list[int]) -> None:
        """With ``share_detections``: every live observer's camera measurements to every other one's pipeline."""
        if self.config.share_detections:
            estimators = [seat.estimator for seat in self.seats]
            assert all(isinstance(e, SensorEstimator) for e in estimators)  # TeamConfig refuses the oracle
            positions = [np.asarray(self._states[o].position) for o in self.team.observers]
            relay_camera_measurements(estimators, self.team.seen, live, self.datalink, self._steps, positions)

    def _ground_frames(self) -> list[GroundFrame | None]:
        """Each observer's ground-camera frame when one is due now (:func:`shared_ground_frames`), else Nones."""
        team, gc, t = self.team, self.team.ground_camera, self.world.time
        if gc is None or not gc.due(t):
            return [None] * len(self.seats)
        first = self.seats[0].estimator
        assert isinstance(first, SensorEstimator)  # a ground camera needs a sensor perception mode
        effects = self.conditions.effects(self._steps, (0.0, 0.0))
        return shared_ground_frames(gc, first.draw_ground_frame, t, effects,
                                    team.seen, self._states,
                                    self._states[team.observers[0]], self.world.hidden)

    def _effects(self, i: int) -> ImageEffects:
        return self.conditions.effects(self._steps, self.seats[i].blur_px)

    def _observation(self, i: int) -> np.ndarray | dict[str, np.ndarray]:
        seat, env, camera = self.seats[i], self.config.env, self.team.cameras[i]
        assert seat.truth is not None and seat.estimate is not None and seat.cam_pose is not None
        vector = observation_vector(self.world, camera.intrinsics, seat.truth, seat.estimate, seat.prev_action,
                                    seat.last_seen_t)
        return observation(env.obs_mode, vector, camera, seat.cam_pose, self._effects(i), seat.estimate.box,
                           env.image_size, env.crop_size)

    def _info(self, i: int, terms: dict[str, float], crashed: str | None, hit: str | None) -> dict[str, Any]:
        seat, cfg = self.seats[i], self._observer_configs[i]
        assert seat.truth is not None and seat.estimate is not None
        others = [d for _, d in self.team.others[i]]
        ground = {} if self.team.ground_camera is None else {
            "ground_camera": {**self.team.ground_camera.info(seat.ground_frame),
                              "follows": self.possible_agents[self.followed], "pointing": self._pointing}}
        return {
            "truth": seat.truth.as_info(cfg.target.model, cfg.target.payload),
            "estimate": seat.estimate.as_info(),
            "reward_terms": terms,
            "crash": crashed,
            "time": seat.truth.t,
            "step": self._steps,
            "target_index": i,
            "collided_with": hit,
            "other_targets": [{**tr.as_info(d.spec.name, d.payload.kind), "truth_id": other_target_id(k)}
                              for k, (d, tr) in enumerate(zip(others, seat.others, strict=True))],
            **ground,
        }

    # ---------------------------------------------------------------------------------
    def truth(self, agent: str) -> Truth:
        """``agent``'s truth of its target at its latest step (a done observer's: the step it was done at)."""
        seat = self.seats[self._index(agent)]
        if seat.truth is None:
            raise RuntimeError("TeamPursuitEnv: call reset() first")
        return seat.truth

    def estimate(self, agent: str) -> Estimate:
        """``agent``'s belief about its target at its latest step (a done observer's: the step it was done at)."""
        self.truth(agent)
        seat = self.seats[self._index(agent)]
        assert seat.estimate is not None
        return seat.estimate

    def _index(self, agent: str) -> int:
        if agent not in self.possible_agents:
            raise ValueError(f"agent: {agent!r} is not allowed; choose from {self.possible_agents}")
        return self.possible_agents.index(agent)

    def render(self) -> np.ndarray | None:
        """RGB uint8: every observer's onboard image with its boxes and its name, tiled two across (then the
        ground camera's latest frame, with a ground camera)."""
        if self.render_mode is None:
            gym.logger.warn("render() called with render_mode=None; pass env={'render_mode': 'rgb_array'}")
            return None
        size = self.config.env.render_size
        tiles = []
        for i, (seat, camera) in enumerate(zip(self.seats, self.team.cameras, strict=True)):
            assert seat.truth is not None and seat.estimate is not None, "call reset() before render()"
            frame = camera.render(seat.cam_pose, size=size, effects=self._effects(i))
            tiles.append(labelled(draw_overlay(frame.rgb, seat.truth, camera.intrinsics, size,
                                               detection=seat.estimate.box,
                                               others=[tr.box for tr in seat.others if tr.box is not None]),
                                  f"{self.possible_agents[i]}{' (done)' if seat.done else ''}"))
        ground = self.seats[self.followed].ground_frame
        if ground is not None:  # the ground camera's latest frame at its pose, boxed with that frame's truth (the
            # drones are drawn where they are now: up to fps-period behind, the boxes lag them by a step or two)
            g = ground.camera.camera
            frame = g.render(ground.pose, size=size, effects=ground.effects)
            tiles.append(labelled(draw_overlay(frame.rgb, ground.truth, g.intrinsics, size,
                                               others=[tr.box for tr in ground.others if tr.box is not None]),
                                  f"ground camera (follows {self.possible_agents[self.followed]})"))
        return tile_two_across(tiles)

