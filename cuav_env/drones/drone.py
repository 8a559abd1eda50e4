"""A flying drone in one physics client: body + rotors + drag + cascaded controller.

Per physics step (240 Hz by default) each rotor's speed follows its command with a
first-order lag, produces thrust ``kf w^2`` and drag torque ``km w^2``; the sum is applied
to the body as one force and one torque in the body frame, together with body drag
``-(c1 + c2 |v|) v``. Gravity is PyBullet's. The controller runs every
``control_every`` physics steps (the attitude/rate loop rate, 120 Hz by default).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import pybullet as p

from cuav_env.drones.builder import BuiltDrone, build_drone
from cuav_env.drones.catalog import DroneSpec
from cuav_env.drones.control import MOTOR_SPINS, CascadedController
from cuav_env.drones.payload import NO_PAYLOAD, Payload


@dataclass(frozen=True, slots=True)
class DroneState:
    """Kinematic state in the world frame (ENU): position, quaternion (x,y,z,w), velocity,
    angular velocity."""

    position: tuple[float, float, float]
    quaternion: tuple[float, float, float, float]
    velocity: tuple[float, float, float]
    angular_velocity: tuple[float, float, float]


class Drone:
    """One controlled multirotor. Use :meth:`physics_step` once per physics step."""

    def __init__(self, client: int, spec: DroneSpec, payload: Payload = NO_PAYLOAD, *,
                 physics_dt: float = 1.0 / 240.0, control_every: int = 2, outer_every: int = 4,
                 position: tuple[float, float, float] = (0.0, 0.0, 1.0)):
        if outer_every % control_every:
            raise ValueError(f"outer_every: {outer_every!r} must be a multiple of control_every ({control_every!r})")
        self.client = client
        self.spec = spec
        self.payload = payload
        self.built: BuiltDrone = build_drone(client, spec, payload, position)
        self.body_id = self.built.body_id
        self.mass = self.built.mass
        self.controller = CascadedController(spec, self.mass)
        self.physics_dt = physics_dt
        self.control_every = control_every
        self.outer_every = outer_every
        self._outer_dt = physics_dt * outer_every
        self._alpha = 1.0 - math.exp(-physics_dt / spec.motor_tau)
        self._c = spec.arm_length / math.sqrt(2.0)
        # yaw reaction torque per newton of thrust: -spin * km/kf for spins (-, +, -, +)
        assert MOTOR_SPINS == (-1.0, 1.0, -1.0, 1.0)
        self._k_yaw = spec.torque_to_thrust
        self._kf = spec.kf
        self._c1, self._c2 = spec.drag_linear, spec.drag_quadratic
        self._omega_max = spec.omega_max()
        # bound pybullet functions: no per-call attribute lookups in the hot loop
        self._get_pose = p.getBasePositionAndOrientation
        self._get_vel = p.getBaseVelocity
        self._force = p.applyExternalForce
        self._torque = p.applyExternalTorque
        self.reset((0.0, 0.0, 1.0), 0.0)

    # ------------------------------------------------------------------------------
    def reset(self, position: tuple[float, float, float], yaw: float,
              velocity: tuple[float, float, float] = (0.0, 0.0, 0.0), roll: float = 0.0, pitch: float = 0.0,
              swing: tuple[float, float] = (0.0, 0.0)) -> None:
        """Place the drone at ``position`` facing ``yaw`` (level unless ``roll``/``pitch``),
        rotors at hover speed; a hanging payload starts ``swing`` = (roll, pitch) rad off vertical."""
        cid = self.client
        quat = p.getQuaternionFromEuler((roll, pitch, yaw))
        p.resetBasePositionAndOrientation(self.body_id, position, quat, physicsClientId=cid)
        p.resetBaseVelocity(self.body_id, velocity, (0.0, 0.0, 0.0), physicsClientId=cid)
        if self.built.payload_link >= 0:
            p.resetJointStateMultiDof(self.body_id, self.built.payload_link,
                                      targetValue=p.getQuaternionFromEuler((swing[0], swing[1], 0.0)),
                                      targetVelocity=[0, 0, 0], physicsClientId=cid)
        self.controller.reset(yaw)
        if velocity != (0.0, 0.0, 0.0):
            self.controller.set_velocity(*velocity, 0.0)
        hover = math.sqrt(self.mass * 9.81 / (4.0 * self._kf))
        self.omega = [hover, hover, hover, hover]
        self.omega_cmd = list(self.omega)
        self._tick = 0
        self._drag = (0.0, 0.0, 0.0)
        self._fresh: tuple | None = None
        self.read_state()

    def read_state(self) -> DroneState:
        """Fresh kinematic state from the physics engine."""
        pos, quat = self._get_pose(self.body_id, physicsClientId=self.client)
        vel, angvel = self._get_vel(self.body_id, physicsClientId=self.client)
        self._fresh = (pos, quat, vel, angvel)  # reused by the next physics_step if no physics ran between
        return DroneState(pos, quat, vel, angvel)

    # --- set-points (forwarded to the controller) -------------------------------------
    def command_velocity(self, vx: float, vy: float, vz: float, yaw_rate: float) -> None:
        """World-frame velocity set-point (m/s) and yaw rate (rad/s)."""
        self.controller.set_velocity(vx, vy, vz, yaw_rate)

    def command_position(self, x: float, y: float, z: float, yaw: float | None = None,
                         speed: float | None = None) -> None:
        """Fly to a world position (waypoint mode) at up to ``speed`` m/s."""
        self.controller.set_position(x, y, z, yaw, speed)

    @property
    def throttle(self) -> float:
        """Mean rotor thrust as a fraction of the maximum (what a pilot calls throttle)."""
        return sum(w * w for w in self.omega) / (4.0 * self._omega_max**2)

    # --- the hot loop ------------------------------------------------------------------
    def physics_step(self) -> None:
        """Advance controller (when due) and rotors by one physics step; apply the forces.
        Call before each ``stepSimulation``."""
        cid, body = self.client, self.body_id
        fresh, self._fresh = self._fresh, None
        if self._tick % self.control_every == 0:
            if fresh is not None:  # read_state() just ran: same physics state, skip the query
                pos, quat, vel, angvel = fresh
            else:
                pos, quat = self._get_pose(body, physicsClientId=cid)
                vel, angvel = self._get_vel(body, physicsClientId=cid)
            ctrl = self.controller
            qx, qy, qz, qw = quat
            if self._tick == 0:
                yaw = math.atan2(2 * (qx * qy + qw * qz), 1 - 2 * (qy * qy + qz * qz))
                ctrl.update_outer(self._outer_dt, pos, vel, yaw)
            self.omega_cmd = ctrl.update_inner(quat, angvel)
            # body drag from the body-frame velocity v_b = R^T v (conjugate rotation), held until
            # the next tick
            vx, vy, vz = vel
            tx, ty, tz = 2 * (qy * vz - qz * vy), 2 * (qz * vx - qx * vz), 2 * (qx * vy - qy * vx)
            bx = vx - qw * tx + (qy * tz - qz * ty)
            by = vy - qw * ty + (qz * tx - qx * tz)
            bz = vz - qw * tz + (qx * ty - qy * tx)
            c = -(self._c1 + self._c2 * math.sqrt(bx * bx + by * by + bz * bz))
            self._drag = (c * bx, c * by, c * bz)
        self._tick = (self._tick + 1) % self.outer_every
        a = self._alpha
        om, cmd = self.omega, self.omega_cmd
        w0 = om[0] + (cmd[0] - om[0]) * a
        w1 = om[1] + (cmd[1] - om[1]) * a
        w2 = om[2] + (cmd[2] - om[2]) * a
        w3 = om[3] + (cmd[3] - om[3]) * a
        om[0], om[1], om[2], om[3] = w0, w1, w2, w3
        kf = self._kf
        f0, f1, f2, f3 = kf * w0 * w0, kf * w1 * w1, kf * w2 * w2, kf * w3 * w3
        # X layout FL, RL, RR, FR at (+c,+c), (-c,+c), (-c,-c), (+c,-c); spins -,+,-,+
        arm = self._c
        dx, dy, dz = self._drag
        self._force(body, -1, (dx, dy, f0 + f1 + f2 + f3 + dz), (0.0, 0.0, 0.0), p.LINK_FRAME, physicsClientId=cid)
        self._torque(body, -1, (arm * (f0 + f1 - f2 - f3), arm * (f1 + f2 - f0 - f3),
                                self._k_yaw * (f0 - f1 + f2 - f3)), p.LINK_FRAME, physicsClientId=cid)
