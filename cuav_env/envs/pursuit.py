"""``PursuitEnv``: an observer drone with one camera chases a target drone.

The env composes parts that each do one job and are testable alone: a :class:`World`
(physics, drones), a :class:`Camera`, a target :mod:`behaviour <cuav_env.scenarios.behaviours>`,
the truth extraction, the observation layout and the reward. One step:

1. the action (heading-frame velocity + yaw rate, in [-1, 1]) becomes the observer's
   velocity set-point; the target's behaviour sets its own;
2. the world advances ``physics_hz / control_hz`` physics steps (controllers and rotors inside);
3. the truth is read (camera pose, target box in full-resolution pixels, range, angles);
4. the observation is filled (from the truth in ``oracle`` mode), the reward is computed.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np

from cuav_env.config import EnvConfig
from cuav_env.envs.conditions import draw_conditions
from cuav_env.envs.intruders import Intruder, fly_intruders, payload_of, place_intruders
from cuav_env.envs.keep_clear import keep_clear
from cuav_env.envs.onboard import crash_reason, image_motion, observation, observation_vector, step_reward
from cuav_env.envs.spaces import OBS_NAMES, action_space, action_to_setpoint, observation_space, parse_action
from cuav_env.envs.stage import ClosesStages, Stage, build_stage
from cuav_env.envs.team_ground import shared_ground_frames
from cuav_env.envs.views import chase_view, draw_overlay
from cuav_env.estimation import Estimate
from cuav_env.estimators import make_estimator
from cuav_env.scenarios.behaviours import Behaviour, FollowPath
from cuav_env.scenarios.presets import SCENARIOS, path_start, sample_start
from cuav_env.sensing import SensorEstimator
from cuav_env.sensors.camera import CameraPose, ImageEffects
from cuav_env.sensors.ground_camera import GroundFrame
from cuav_env.truth import Truth, compute_truth


class PursuitEnv(ClosesStages, gym.Env):
    """Counter-UAV pursuit. Keyword arguments are the fields of :class:`~cuav_env.config.EnvConfig`."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(self, config: EnvConfig | None = None, **kwargs: Any):
        if config is not None and kwargs:
            raise ValueError("PursuitEnv: pass either config or keyword arguments, not both")
        self.config = config if config is not None else EnvConfig.from_dict(kwargs)
        cfg = self.config
        self.render_mode = cfg.render_mode
        self.metadata = {**self.metadata, "render_fps": cfg.control_hz}
        self.observation_space = observation_space(cfg.obs_mode, cfg.image_size, cfg.crop_size)
        self.action_space = action_space()
        self.obs_fields: tuple[str, ...] = OBS_NAMES
        self.control_dt = 1.0 / cfg.control_hz
        self.scenario = SCENARIOS[cfg.scenario]

        self.target_payload = payload_of(cfg.target)
        self._stages: dict[str, Stage] = {}
        self._closed = False
        self._behaviour_override: Behaviour | None = None
        self._use_stage(cfg.world[0])  # the first world is built now, others when first drawn
        self._max_yaw_rate = math.radians(self.observer.spec.max_yaw_rate_deg)
        self.estimator = make_estimator(cfg, self.target_payload.loaded)
        self._truth: Truth | None = None
        self._intruder_truths: tuple[Truth, ...] = ()
        self._estimate: Estimate | None = None

    def _use_stage(self, name: str) -> None:
        if name not in self._stages:
            self._stages[name] = build_stage(self.config, name, self.target_payload)
        stage = self._stages[name]
        self.stage = stage
        self.world, self.observer, self.target = stage.world, stage.observer, stage.target
        self._behaviour = self._behaviour_override or stage.behaviour
        self.camera = stage.camera
        self.ground_camera = stage.ground_camera
        self.intruders: tuple[Intruder, ...] = stage.intruders

    @property
    def behaviour(self) -> Behaviour:
        """The target's behaviour: the scenario's, or one you set (kept through resets and world changes)."""
        return self._behaviour

    @behaviour.setter
    def behaviour(self, value: Behaviour) -> None:
        self._behaviour = self._behaviour_override = value

    # ---------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode. ``options`` may fix ``observer_start`` / ``target_start`` as
        (x, y, z, yaw) instead of drawing them from the scenario."""
        if self._closed:
            raise ValueError("reset: this env was closed; make a new one (gym.make) to run more episodes")
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = set(options) - {"observer_start", "target_start"}
        if unknown:
            raise ValueError(f"reset options: {sorted(unknown)} not allowed; allowed: "
                             "['observer_start', 'target_start']")
        worlds = self.config.world
        self._use_stage(worlds[int(self.np_random.integers(len(worlds)))] if len(worlds) > 1 else worlds[0])
        self.conditions = draw_conditions(self.config.weather, self.config.sensor, self.np_random, self.config.shadows)
        self.camera.sky, self.camera.lighting = self.conditions.sky, self.conditions.lighting
        if self.ground_camera is not None:
            self.ground_camera.camera.sky = self.conditions.sky
            self.ground_camera.camera.lighting = self.conditions.lighting
        obs_pos, obs_yaw, tgt_pos, tgt_yaw = sample_start(self.scenario, self.np_random,
                                                          self.config.observer.start_altitude)
        if isinstance(self.behaviour, FollowPath):  # a drawn path starts where it was drawn (world heights)
            obs_pos, obs_yaw, tgt_pos, tgt_yaw = path_start(self.behaviour.points, self.world.clearance)
        else:
            obs_pos, tgt_pos = self.world.lift(obs_pos), self.world.lift(tgt_pos)  # above terrain and obstacles
        if "observer_start" in options:
            *obs_pos, obs_yaw = self._start_option("observer_start", options["observer_start"])
        if "target_start" in options:
            *tgt_pos, tgt_yaw = self._start_option("target_start", options["target_start"])
        obs_pos, tgt_pos = np.asarray(obs_pos, dtype=float), np.asarray(tgt_pos, dtype=float)
        self.world.reset_time()
        self.observer.reset(tuple(obs_pos), obs_yaw)
        self.target.reset(tuple(tgt_pos), tgt_yaw)
        self.behaviour.reset(self.np_random, tgt_pos, obs_pos)
        self._prev_action = (0.0, 0.0, 0.0, 0.0)
        self._crash_charged = False
        self._last_seen_t = 0.0  # a target never seen counts as lost since the episode start
        self._steps = 0
        self._last_uv: tuple[float, float] | None = None
        self._ground_frame: GroundFrame | None = None
        if self.ground_camera is not None:  # its own stream: the other sensors draw the same noise without it
            self.ground_camera.reset(self.np_random.spawn(1)[0])
        if self.intruders:  # their own stream too: the target starts and flies as it would without them
            place_intruders(self.intruders, self.scenario, self.np_random.spawn(1)[0], obs_pos, obs_yaw, tgt_pos,
                            self.world.lift, self.world.clearance)
        truth = self._observe_truth()
        self.estimator.reset(self.np_random, truth)
        estimate = self._estimate_now(truth)
        return self._observation(truth, estimate), self._info(truth, estimate, {}, crashed=None)

    @staticmethod
    def _start_option(name: str, value: Any) -> tuple[float, float, float, float]:
        try:
            x, y, z, yaw = (float(v) for v in value)
        except (TypeError, ValueError):
            raise ValueError(f"reset options.{name}: {value!r} is not allowed; expected (x, y, z, yaw)") from None
        if not all(math.isfinite(v) for v in (x, y, z, yaw)) or z < 1.0:
            raise ValueError(f"reset options.{name}: {value!r} is not allowed; need finite values and z >= 1 m")
        return x, y, z, yaw

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._closed:
            raise ValueError("step: this env was closed; make a new one (gym.make) to run more episodes")
        cfg = self.config
        act = parse_action(action)
        spec = self.observer.spec
        truth = self.truth
        vx, vy, vz, yaw_rate = action_to_setpoint(act, truth.observer_yaw, spec.max_speed, spec.max_climb,
                                                  spec.max_descent, self._max_yaw_rate)
        if cfg.keep_clear_m is not None:
            own, others = self.estimator.known_drones(truth.t)
            vx, vy, vz = keep_clear((vx, vy, vz), own, others, cfg.keep_clear_m, spec.max_speed, spec.max_climb,
                                    spec.max_descent)
        self.observer.command_velocity(vx, vy, vz, yaw_rate)
        self.behaviour.update(self.world.time, self.target, truth.target, truth.observer)
        fly_intruders(self.intruders, self.world.time, [tr.target for tr in self._intruder_truths], truth.observer)
        self.world.step(cfg.substeps)
        self._steps += 1

        truth = self._observe_truth()
        crashed = self._crash_reason(truth)
        # stepping on after a crash: its penalty is charged once
        reward, terms, self._crash_charged = step_reward(cfg.reward, self.camera.intrinsics, truth, act,
                                                         self._prev_action, crashed, self._crash_charged)
        self._prev_action = act
        terminated = crashed is not None
        estimate = self._estimate_now(truth)
        # uncapped: the observation's time since seen stops at TIME_SINCE_SEEN_CAP, a timeout may be longer
        lost = cfg.lost_timeout_s is not None and truth.t - self._last_seen_t >= cfg.lost_timeout_s
        terminated = terminated or lost
        obs = self._observation(truth, estimate)
        info = self._info(truth, estimate, terms, crashed)
        info["lost"] = lost
        return obs, float(reward), terminated, False, info

    # ---------------------------------------------------------------------------------
    def _observe_truth(self) -> Truth:
        observer, target = self.observer.read_state(), self.target.read_state()
        cam_pose = self.camera.pose(observer.position, observer.quaternion)
        exposure_frames = self.config.camera.exposure_s * self.config.control_hz
        self._blur_px, self._last_uv = image_motion(self.camera, cam_pose, target.position, self._last_uv,
                                                    exposure_frames)
        exact = self.config.perception != "oracle"  # sensor modes need the mask box and visibility
        hide = self.world.hidden if exact else None
        truth = compute_truth(self.world.time, self.camera, cam_pose, observer, self.target, target, exact=exact,
                              hide=hide)
        self._intruder_truths = tuple(
            compute_truth(self.world.time, self.camera, cam_pose, observer, it.drone, it.drone.read_state(),
                          exact=exact, hide=hide) for it in self.intruders)
        self._truth = truth
        self._cam_pose = cam_pose
        return truth

    def _take_ground_frame(self, truth: Truth) -> GroundFrame | None:
        """The ground camera's frame when one is due at this step: its pose, the truth through it and its
        detections and encoder reading (drawn as a team's are: :func:`shared_ground_frames` for one observer)."""
        gc = self.ground_camera
        if gc is None or not gc.due(truth.t):
            return None
        assert isinstance(self.estimator, SensorEstimator)  # a ground camera needs a sensor perception mode
        drones = (self.target, *(it.drone for it in self.intruders))
        states = dict(zip(drones, (truth.target, *(tr.target for tr in self._intruder_truths)), strict=True))
        self._ground_frame = shared_ground_frames(gc, self.estimator.draw_ground_frame, truth.t,
                                                  self.conditions.effects(self._steps, (0.0, 0.0)), [drones], states,
                                                  truth.observer, self.world.hidden)[0]
        return self._ground_frame

    def _estimate_now(self, truth: Truth) -> Estimate:
        ground = self._take_ground_frame(truth)
        estimate = self.estimator.update(truth, self.camera, self._cam_pose, self.effects(), ground=ground,
                                         others=self._intruder_truths)
        if self.ground_camera is not None and estimate.has_track and estimate.position_world is not None:
            # the head follows the belief, never the truth
            self.ground_camera.point_at(np.asarray(estimate.position_world), self.control_dt)
        if estimate.in_view:
            self._last_seen_t = estimate.t
        self._estimate = estimate
        return estimate

    @property
    def truth(self) -> Truth:
        """Ground truth of the latest step (after ``reset``)."""
        if self._truth is None:
            raise RuntimeError("PursuitEnv: call reset() first")
        return self._truth

    @property
    def estimate(self) -> Estimate:
        """The observer's belief at the latest step (what the observation was built from)."""
        self.truth  # noqa: B018 - raises before reset
        assert self._estimate is not None
        return self._estimate

    @property
    def intruder_truths(self) -> tuple[Truth, ...]:
        """Ground truth of each of ``other_targets`` at the latest step, as the onboard camera sees it."""
        self.truth  # noqa: B018 - raises before reset
        return self._intruder_truths

    @property
    def ground_frame(self) -> GroundFrame | None:
        """The ground camera's latest frame: its pose, the truth through it and its image effects (None: no
        ground camera or no frame yet)."""
        self.truth  # noqa: B018 - raises before reset
        return self._ground_frame

    @property
    def camera_pose(self) -> CameraPose:
        """The onboard camera's pose at the latest step."""
        self.truth  # noqa: B018 - raises before reset
        return self._cam_pose

    def _crash_reason(self, truth: Truth) -> str | None:
        bodies = [(self.target.spec.span, truth.target),
                  *((it.drone.spec.span, tr.target) for it, tr in zip(self.intruders, self._intruder_truths,
                                                                     strict=True))]
        return crash_reason(self.world, self.observer.spec.span, truth.observer, bodies)

    def _observation(self, truth: Truth, est: Estimate) -> np.ndarray | dict[str, np.ndarray]:
        """The observation in the configured ``obs_mode``."""
        cfg = self.config
        vector = observation_vector(self.world, self.camera.intrinsics, truth, est, self._prev_action,
                                    self._last_seen_t)
        return observation(cfg.obs_mode, vector, self.camera, self._cam_pose, self.effects(), est.box,
                           cfg.image_size, cfg.crop_size)

    def effects(self) -> ImageEffects:
        """Weather and sensor effects of the current frame, with the motion blur of the
        target's image motion over the exposure."""
        return self.conditions.effects(self._steps, self._blur_px)

    def _info(self, truth: Truth, est: Estimate, terms: dict[str, float], crashed: str | None) -> dict[str, Any]:
        info = {
            "truth": truth.as_info(self.target.spec.name, self.target_payload.kind),
            "estimate": est.as_info(),
            "reward_terms": terms,
            "crash": crashed,
            "time": truth.t,
            "step": self._steps,
        }
        if self.ground_camera is not None:
            info["ground_camera"] = self.ground_camera.info(self._ground_frame)
        if self.intruders:
            info["other_targets"] = [
                {**tr.as_info(it.model, it.drone.payload.kind), "truth_id": it.truth_id}
                for it, tr in zip(self.intruders, self._intruder_truths, strict=True)]
        return info

    # ---------------------------------------------------------------------------------
    def render(self) -> np.ndarray | None:
        """RGB uint8 (h, w, 3): the onboard camera with the target box drawn, or a chase view."""
        if self.render_mode is None:
            gym.logger.warn("render() called with render_mode=None; pass render_mode='rgb_array'")
            return None
        truth = self._truth
        assert truth is not None, "call reset() before render()"
        w, h = self.config.render_size
        if self.config.render_view == "chase":
            return chase_view(self.camera, truth, (w, h))
        frame = self.camera.render(self._cam_pose, size=(w, h), effects=self.effects())
        return draw_overlay(frame.rgb, truth, self.camera.intrinsics, (w, h), detection=self._estimate.box,
                            others=[tr.box for tr in self._intruder_truths if tr.box is not None])

