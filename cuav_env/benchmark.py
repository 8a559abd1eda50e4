"""Speed and flight-quality benchmark of the simulator (``cuav benchmark``).

Speeds are compared as ratios measured in the same run, interleaved round by round (bare,
env, bare, env, ...) so a busy machine slows both sides alike; the medians are reported.

* **bare loop**: the same bodies in the same PyBullet client, the same physics sub-steps;
  per sub-step and per body it reads the base pose and velocity and applies one force and
  one torque (what any force-controlled drone simulator must do at the least), then
  ``stepSimulation``. No controller, no rotors, no env. Measured twice: written with
  ``BulletClient`` method calls (the usual one-client-per-env idiom; this is the reference
  of ~7,000 steps/s quoted for these machines) and with raw ``pybullet`` calls plus
  ``physicsClientId`` (the fastest possible form, the one the env itself uses).
* **env**: ``PursuitEnv.step`` in oracle mode, no rendering, one observer + one target,
  30 Hz control / 240 Hz physics, seeded random actions.
"""

from __future__ import annotations

import math
import platform
import time
from typing import Any

import numpy as np
import pybullet as p

from cuav_env.config import EnvConfig
from cuav_env.drones.catalog import get_spec
from cuav_env.envs.pursuit import PursuitEnv
from cuav_env.world import World


def bare_loop(env: PursuitEnv, steps: int, bullet_client: bool = False) -> float:
    """Seconds per env step of the bare PyBullet loop on ``env``'s own bodies."""
    cid = env.world.client
    bodies = [(d.body_id, d.mass * 9.81) for d in env.world.drones]
    substeps = env.config.substeps
    frame = p.LINK_FRAME
    t0 = time.perf_counter()
    if bullet_client:
        bc = env.world.bullet
        for _ in range(steps):
            for _ in range(substeps):
                for body, weight in bodies:
                    bc.getBasePositionAndOrientation(body)
                    bc.getBaseVelocity(body)
                    bc.applyExternalForce(body, -1, (0.0, 0.0, weight), (0.0, 0.0, 0.0), frame)
                    bc.applyExternalTorque(body, -1, (0.0, 0.0, 0.0), frame)
                bc.stepSimulation()
        return (time.perf_counter() - t0) / steps
    get_pose, get_vel = p.getBasePositionAndOrientation, p.getBaseVelocity
    force, torque, step = p.applyExternalForce, p.applyExternalTorque, p.stepSimulation
    for _ in range(steps):
        for _ in range(substeps):
            for body, weight in bodies:
                get_pose(body, physicsClientId=cid)
                get_vel(body, physicsClientId=cid)
                force(body, -1, (0.0, 0.0, weight), (0.0, 0.0, 0.0), frame, physicsClientId=cid)
                torque(body, -1, (0.0, 0.0, 0.0), frame, physicsClientId=cid)
            step(physicsClientId=cid)
    return (time.perf_counter() - t0) / steps


def env_loop(env: PursuitEnv, steps: int, rng: np.random.Generator) -> float:
    """Seconds per ``env.step`` with smooth random actions (resets when an episode ends)."""
    actions = np.clip(np.cumsum(rng.normal(0.0, 0.05, size=(steps, 4)), axis=0), -1, 1).astype(np.float32)
    t0 = time.perf_counter()
    for a in actions:
        _, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            env.reset()
    return (time.perf_counter() - t0) / steps


def speed(config: EnvConfig, steps: int, rounds: int, seed: int) -> dict[str, Any]:
    """Interleaved bare/env rounds; median steps/s of each and the median ratio."""
    env = PursuitEnv(config)
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    env_loop(env, 200, rng)  # warm-up
    bare, bare_bc, envs = [], [], []
    for _ in range(rounds):
        env.reset(seed=seed)
        bare.append(bare_loop(env, steps))
        env.reset(seed=seed)
        bare_bc.append(bare_loop(env, steps, bullet_client=True))
        env.reset(seed=seed)
        envs.append(env_loop(env, steps, rng))
    env.close()
    ratios = [b / e for b, e in zip(bare, envs, strict=True)]
    ratios_bc = [b / e for b, e in zip(bare_bc, envs, strict=True)]
    return {
        "env_steps_per_s": 1.0 / float(np.median(envs)),
        "bare_bullet_client_steps_per_s": 1.0 / float(np.median(bare_bc)),
        "ratio_env_over_bare_bullet_client": float(np.median(ratios_bc)),
        "bare_raw_steps_per_s": 1.0 / float(np.median(bare)),
        "ratio_env_over_bare_raw": float(np.median(ratios)),
        "ratio_raw_min": float(np.min(ratios)),
        "ratio_raw_max": float(np.max(ratios)),
        "attitude_hz": config.attitude_hz,
        "physics_hz": config.physics_hz,
        "control_hz": config.control_hz,
    }


def step_response(model: str, attitude_hz: float, physics_hz: float = 240.0, step_mps: float = 5.0
                  ) -> dict[str, float]:
    """Forward velocity step from hover: time to 90 %, overshoot, and hover drift over 10 s."""
    control_every = round(physics_hz / attitude_hz)
    world = World(physics_hz, control_every=control_every, outer_every=2 * control_every)
    drone = world.add_drone(get_spec(model), position=(0.0, 0.0, 30.0))
    drone.reset((0.0, 0.0, 30.0), 0.0)
    hz = round(physics_hz)
    world.step(10 * hz)
    drift = math.dist(drone.read_state().position, (0.0, 0.0, 30.0))
    drone.command_velocity(step_mps, 0.0, 0.0, 0.0)
    v = []
    for _ in range(3 * hz):
        world.step(1)
        v.append(drone.read_state().velocity[0])
    world.close()
    v_arr = np.asarray(v)
    reached = np.flatnonzero(v_arr >= 0.9 * step_mps)
    return {
        "t90_s": float(reached[0] + 1) / physics_hz if reached.size else math.inf,
        "overshoot_pct": float(max(0.0, v_arr.max() / step_mps - 1.0) * 100.0),
        "hover_drift_10s_m": float(drift),
    }


def run(steps: int = 2000, rounds: int = 5, seed: int = 0) -> dict[str, Any]:
    """The whole benchmark as a JSON-ready dict."""
    default = EnvConfig()
    result: dict[str, Any] = {
        "what": "PursuitEnv oracle mode, no rendering, 1 observer + 1 target; bare = same bodies and sub-steps, "
                "read pose+velocity and apply force+torque per body per sub-step",
        "command": f"cuav benchmark --steps {steps} --rounds {rounds} --seed {seed}",
        "machine": {"python": platform.python_version(), "processor": platform.processor() or platform.machine(),
                    "pybullet": p.getAPIVersion()},
        "speed": speed(default, steps, rounds, seed),
        "speed_attitude_240hz": speed(default.replace(attitude_hz=240.0), steps, max(2, rounds // 2), seed),
        "flight_quality": {
            hz: {m: step_response(m, hz) for m in ("observer", "phantom", "inspire", "fpv")}
            for hz in (120.0, 240.0)
        },
    }
    return result
