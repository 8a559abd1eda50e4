"""Cascaded multirotor controller: position -> velocity -> attitude -> body rates -> motors.

The structure is the one flight stacks use (PX4, ArduPilot): an outer velocity loop turns a
velocity error into a wanted acceleration, hence a thrust vector (tilt limited to the type's
maximum); a geometric attitude loop on SO(3) turns the attitude error into wanted body
rates; a rate loop turns the rate error into torques; a mixer turns collective thrust and
torques into per-motor thrusts, saturating at the motors' limits with roll/pitch priority
over yaw. Targets use the position mode (a P loop feeding the velocity loop).

Gains are derived from the airframe so every catalog type flies with the same character:
the rate loop is tuned against the motor time constant (damping ~0.6), the attitude and
velocity loops are each several times slower than the loop inside them.

Everything here is scalar Python on purpose: for one drone, a few hundred float operations
in plain Python cost less than the call overhead of small NumPy arrays.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from cuav_env.drones.catalog import GRAVITY, DroneSpec
from cuav_env.drones.visuals import MOTOR_ANGLES

MOTOR_SPINS = (-1.0, 1.0, -1.0, 1.0)
"""Spin of each motor (+1 = counter-clockwise seen from above), X layout FL, RL, RR, FR."""


@dataclass(frozen=True)
class ControlGains:
    """Loop gains (SI, per second). ``from_spec`` derives them from the airframe."""

    vel_p: float
    vel_i: float
    vel_i_limit: float  # m/s^2 of integral authority
    att_p: float
    yaw_p: float
    rate_p_rp: float
    rate_p_yaw: float
    pos_p: float

    @staticmethod
    def from_spec(spec: DroneSpec) -> ControlGains:
        rate = 0.45 / spec.motor_tau
        return ControlGains(vel_p=2.6, vel_i=0.5, vel_i_limit=2.0, att_p=min(9.0, 0.45 * rate),
                            yaw_p=3.0, rate_p_rp=rate, rate_p_yaw=0.5 * rate, pos_p=0.9)


def mixer_matrix(spec: DroneSpec) -> list[list[float]]:
    """Rows map (T, tau_x, tau_y, tau_z) to each motor's thrust: the inverse of the
    allocation T = sum f, tau_x = sum y f, tau_y = -sum x f, tau_z = -sum s k f."""
    r = spec.arm_length
    k = spec.torque_to_thrust
    rows = []
    for a, s in zip(MOTOR_ANGLES, MOTOR_SPINS, strict=True):
        x, y = r * math.cos(a), r * math.sin(a)
        # symmetric X layout: the inverse has this closed form
        rows.append([0.25, 0.25 / y, -0.25 / x, -0.25 * s / k])
    return rows


class CascadedController:
    """Turns set-points into per-motor rotor speed commands (rad/s) for one drone."""

    def __init__(self, spec: DroneSpec, mass: float, gains: ControlGains | None = None):
        self.spec = spec
        self.mass = mass
        self.gains = gains or ControlGains.from_spec(spec)
        self.inertia = spec.inertia
        self.mix = mixer_matrix(spec)
        self.kf = spec.kf
        self.f_max = spec.kf * spec.omega_max() ** 2
        self.f_min = 0.02 * self.f_max
        self.tan_tilt = math.tan(math.radians(spec.max_tilt_deg))
        self.max_speed = spec.max_speed
        self.max_climb = spec.max_climb
        self.max_descent = spec.max_descent
        self.max_yaw_rate = math.radians(spec.max_yaw_rate_deg)
        self.max_rate_rp = math.radians(300.0)
        c = spec.arm_length / math.sqrt(2.0)
        self._roll_gain = 0.25 / c  # closed-form X-layout inverse, see mixer_matrix
        self._pitch_gain = 0.25 / c
        self._yaw_gain = 0.25 / spec.torque_to_thrust
        self._inv_kf = 1.0 / spec.kf
        self.reset(0.0)

    def reset(self, yaw: float) -> None:
        """Clear integrators; hold heading ``yaw``; hover set-point."""
        self.int_x = self.int_y = self.int_z = 0.0
        self.yaw_sp = yaw
        self.vel_sp = (0.0, 0.0, 0.0)
        self.yaw_rate_sp = 0.0
        self.pos_sp: tuple[float, float, float] | None = None
        self.pos_speed = self.max_speed
        self.last_thrust = self.mass * GRAVITY
        self.force_sp = (0.0, 0.0, self.mass * GRAVITY)
        cy, sy = math.cos(yaw), math.sin(yaw)
        self.axes_sp = (cy, sy, 0.0, -sy, cy, 0.0, 0.0, 0.0, 1.0)

    # --- set-points -------------------------------------------------------------------
    def set_velocity(self, vx: float, vy: float, vz: float, yaw_rate: float) -> None:
        """World-frame velocity set-point (m/s) and yaw rate (rad/s), clipped to the limits."""
        h = math.hypot(vx, vy)
        if h > self.max_speed:
            vx, vy = vx * self.max_speed / h, vy * self.max_speed / h
        vz = min(self.max_climb, max(-self.max_descent, vz))
        self.vel_sp = (vx, vy, vz)
        self.yaw_rate_sp = min(self.max_yaw_rate, max(-self.max_yaw_rate, yaw_rate))
        self.pos_sp = None

    def set_position(self, x: float, y: float, z: float, yaw: float | None = None, speed: float | None = None
                     ) -> None:
        """Fly to a world position at up to ``speed`` m/s; face ``yaw`` if given."""
        self.pos_sp = (x, y, z)
        self.pos_speed = min(self.max_speed, speed) if speed is not None else self.max_speed
        self.yaw_rate_sp = 0.0
        if yaw is not None:
            self.yaw_sp = yaw

    # --- outer loop: position / velocity -> thrust vector and desired attitude -------
    def update_outer(self, dt: float, pos: tuple, vel: tuple, yaw: float) -> None:
        """Velocity (and position) loop: sets the wanted thrust vector and body axes."""
        g = self.gains
        if self.pos_sp is not None:
            ex, ey, ez = self.pos_sp[0] - pos[0], self.pos_sp[1] - pos[1], self.pos_sp[2] - pos[2]
            vx_sp, vy_sp, vz_sp = g.pos_p * ex, g.pos_p * ey, g.pos_p * ez
            h = math.hypot(vx_sp, vy_sp)
            if h > self.pos_speed:
                vx_sp, vy_sp = vx_sp * self.pos_speed / h, vy_sp * self.pos_speed / h
            vz_sp = min(self.max_climb, max(-self.max_descent, vz_sp))
        else:
            vx_sp, vy_sp, vz_sp = self.vel_sp

        # velocity -> acceleration (PI with clamped integral)
        evx, evy, evz = vx_sp - vel[0], vy_sp - vel[1], vz_sp - vel[2]
        lim = g.vel_i_limit
        self.int_x = min(lim, max(-lim, self.int_x + g.vel_i * evx * dt))
        self.int_y = min(lim, max(-lim, self.int_y + g.vel_i * evy * dt))
        self.int_z = min(lim, max(-lim, self.int_z + g.vel_i * evz * dt))
        ax = g.vel_p * evx + self.int_x
        ay = g.vel_p * evy + self.int_y
        az = g.vel_p * evz + self.int_z
        az = min(az, self.f_max * 4.0 * 0.9 / self.mass - GRAVITY)
        az = max(az, -0.7 * GRAVITY)
        # tilt limit: horizontal acceleration bounded by the vertical thrust available
        ah_max = (GRAVITY + az) * self.tan_tilt
        ah = math.hypot(ax, ay)
        if ah > ah_max:
            ax, ay = ax * ah_max / ah, ay * ah_max / ah
        fx, fy, fz = self.mass * ax, self.mass * ay, self.mass * (az + GRAVITY)
        fn = math.sqrt(fx * fx + fy * fy + fz * fz)
        zdx, zdy, zdz = fx / fn, fy / fn, fz / fn

        # heading set-point (integrated yaw rate, kept near the actual heading)
        self.yaw_sp += self.yaw_rate_sp * dt
        dyaw = math.remainder(self.yaw_sp - yaw, math.tau)
        if abs(dyaw) > 0.6:
            self.yaw_sp = yaw + math.copysign(0.6, dyaw)
        cy, sy = math.cos(self.yaw_sp), math.sin(self.yaw_sp)
        # desired body axes: y_d = z_d x x_c / |.|, x_d = y_d x z_d
        ydx, ydy, ydz = -zdz * sy, zdz * cy, zdx * sy - zdy * cy
        n = math.sqrt(ydx * ydx + ydy * ydy + ydz * ydz)
        ydx, ydy, ydz = ydx / n, ydy / n, ydz / n
        xdx, xdy, xdz = ydy * zdz - ydz * zdy, ydz * zdx - ydx * zdz, ydx * zdy - ydy * zdx
        self.force_sp = (fx, fy, fz)
        self.axes_sp = (xdx, xdy, xdz, ydx, ydy, ydz, zdx, zdy, zdz)

    # --- inner loops: attitude -> rates -> torques -> motors ---------------------------
    def update_inner(self, quat: tuple, angvel_world: tuple) -> tuple[float, float, float, float]:
        """Attitude and rate loops plus mixing; returns the 4 rotor speed commands (rad/s)."""
        g = self.gains
        qx, qy, qz, qw = quat
        xx, yy, zz = qx * qx, qy * qy, qz * qz
        xy, xz, yz, wx, wy, wz = qx * qy, qx * qz, qy * qz, qw * qx, qw * qy, qw * qz
        r00, r01, r02 = 1 - 2 * (yy + zz), 2 * (xy - wz), 2 * (xz + wy)
        r10, r11, r12 = 2 * (xy + wz), 1 - 2 * (xx + zz), 2 * (yz - wx)
        r20, r21, r22 = 2 * (xz - wy), 2 * (yz + wx), 1 - 2 * (xx + yy)
        fx, fy, fz = self.force_sp
        thrust = max(0.0, fx * r02 + fy * r12 + fz * r22)  # projected on the current body z
        xdx, xdy, xdz, ydx, ydy, ydz, zdx, zdy, zdz = self.axes_sp
        # attitude error e_R = 1/2 vee(Rd^T R - R^T Rd), with (Rd^T R)_ij = d_i . r_j
        m01 = xdx * r01 + xdy * r11 + xdz * r21
        m02 = xdx * r02 + xdy * r12 + xdz * r22
        m10 = ydx * r00 + ydy * r10 + ydz * r20
        m12 = ydx * r02 + ydy * r12 + ydz * r22
        m20 = zdx * r00 + zdy * r10 + zdz * r20
        m21 = zdx * r01 + zdy * r11 + zdz * r21
        mr, kp = self.max_rate_rp, g.att_p
        p_sp = -0.5 * kp * (m21 - m12)
        q_sp = -0.5 * kp * (m02 - m20)
        r_sp = -0.5 * g.yaw_p * (m10 - m01) + self.yaw_rate_sp
        p_sp = mr if p_sp > mr else (-mr if p_sp < -mr else p_sp)
        q_sp = mr if q_sp > mr else (-mr if q_sp < -mr else q_sp)
        my = self.max_yaw_rate
        r_sp = my if r_sp > my else (-my if r_sp < -my else r_sp)
        # body rates: R^T omega_world
        wxw, wyw, wzw = angvel_world
        p = r00 * wxw + r10 * wyw + r20 * wzw
        q = r01 * wxw + r11 * wyw + r21 * wzw
        r = r02 * wxw + r12 * wyw + r22 * wzw
        ixx, iyy, izz = self.inertia
        self.last_thrust = thrust
        return self.mix_to_speeds(thrust, ixx * g.rate_p_rp * (p_sp - p), iyy * g.rate_p_rp * (q_sp - q),
                                  izz * g.rate_p_yaw * (r_sp - r))

    def update(self, dt: float, pos: tuple, quat: tuple, vel: tuple, angvel_world: tuple
               ) -> tuple[float, float, float, float]:
        """Outer and inner loops in one call (what a single-rate controller would do)."""
        qx, qy, qz, qw = quat
        yaw = math.atan2(2 * (qx * qy + qw * qz), 1 - 2 * (qy * qy + qz * qz))
        self.update_outer(dt, pos, vel, yaw)
        return self.update_inner(quat, angvel_world)

    def mix_to_speeds(self, thrust: float, tx: float, ty: float, tz: float) -> tuple[float, float, float, float]:
        """Per-motor speed commands for collective ``thrust`` and body torques, saturating at
        the motor limits: roll/pitch keep priority over collective, yaw gets what is left.

        Uses the closed-form inverse of the symmetric X allocation (see :func:`mixer_matrix`).
        """
        f_min, f_max = self.f_min, self.f_max
        base = 0.25 * thrust
        a, b = self._roll_gain * tx, self._pitch_gain * ty
        # motors FL, RL, RR, FR: roll (+y side up) and pitch contributions
        rp0, rp1, rp2, rp3 = a - b, a + b, -a + b, -a - b
        y = self._yaw_gain * tz  # yaw share: +y on FL/RR, -y on RL/FR
        hi = max(rp0, rp1, rp2, rp3)
        lo = -hi  # the four contributions are symmetric about zero
        span = f_max - f_min
        if hi - lo > span:
            s = span / (hi - lo)
            rp0, rp1, rp2, rp3, hi, lo = rp0 * s, rp1 * s, rp2 * s, rp3 * s, hi * s, lo * s
        if base + hi > f_max:
            base = f_max - hi
        if base + lo < f_min:
            base = f_min - lo
        f0, f1, f2, f3 = base + rp0, base + rp1, base + rp2, base + rp3
        if y != 0.0:  # largest yaw share that keeps every motor inside its limits
            ay = abs(y)
            up0, up2 = (f_max - f0, f_max - f2) if y > 0 else (f0 - f_min, f2 - f_min)
            up1, up3 = (f1 - f_min, f3 - f_min) if y > 0 else (f_max - f1, f_max - f3)
            room = min(up0, up1, up2, up3)
            if room < ay:
                y = math.copysign(max(room, 0.0), y)
            f0, f1, f2, f3 = f0 + y, f1 - y, f2 + y, f3 - y
        ikf = self._inv_kf
        return (math.sqrt(max(f0, f_min) * ikf), math.sqrt(max(f1, f_min) * ikf),
                math.sqrt(max(f2, f_min) * ikf), math.sqrt(max(f3, f_min) * ikf))
