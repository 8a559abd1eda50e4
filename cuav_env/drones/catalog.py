"""The drone catalog: real-world dimensions, mass, motors, limits and colours per type.

Figures come from the manufacturers' published specifications where they exist (mass,
diagonal wheelbase, propeller size, maximum speeds and climb rates, maximum tilt in the
sport/standard modes). What no spec sheet gives is derived, and how is written next to it:

* rotor thrust coefficient ``kf = C_T * rho * D^4 / (4 pi^2)`` (N per (rad/s)^2) with
  ``C_T = 0.11`` (typical fixed-pitch multirotor propeller), ``rho = 1.225`` kg/m^3;
* rotor drag-torque coefficient ``km = kf * 0.065 * D`` (m), i.e. ``C_P/(2 pi C_T)`` with
  ``C_P = 0.045``;
* maximum rotor speed from the thrust-to-weight ratio: ``4 kf w_max^2 = TWR * m * g``;
* inertia from a mass split: 70 % in the central body (solid box), 30 % in the four
  motor/propeller groups (point masses at the arm tips);
* body drag ``F = -(c1 v + c2 |v| v)`` per body axis, with ``c1`` (rotor "induced" drag,
  linear) chosen per type and ``c2`` solved so that the terminal speed at maximum tilt is
  10 % above the rated maximum speed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

GRAVITY = 9.81
AIR_DENSITY = 1.225
THRUST_COEFF = 0.11
POWER_COEFF = 0.045


@dataclass(frozen=True)
class DroneSpec:
    """Everything the builder, the dynamics and the controller need about one drone type."""

    name: str
    display_name: str
    size_class: str  # "large" | "mid" | "small"
    mass: float  # kg, airframe with battery and camera, without payload
    diagonal: float  # m, motor-to-motor wheelbase
    prop_diameter: float  # m
    body_size: tuple[float, float, float]  # m, central body length (x), width (y), height (z)
    thrust_to_weight: float
    motor_tau: float  # s, first-order motor speed time constant
    max_tilt_deg: float
    max_speed: float  # m/s horizontal
    max_climb: float  # m/s
    max_descent: float  # m/s
    max_yaw_rate_deg: float  # deg/s
    drag_linear: float  # N/(m/s), c1
    colors: dict[str, tuple[float, float, float, float]] = field(default_factory=dict)

    @property
    def arm_length(self) -> float:
        """Centre-to-motor distance (m)."""
        return 0.5 * self.diagonal

    @property
    def span(self) -> float:
        """Tip-to-tip size including propellers (m): what a camera sees of it, roughly."""
        return self.diagonal + self.prop_diameter

    @property
    def kf(self) -> float:
        """Thrust coefficient: thrust = kf * omega^2 (N, omega in rad/s)."""
        return THRUST_COEFF * AIR_DENSITY * self.prop_diameter**4 / (4.0 * math.pi**2)

    @property
    def km(self) -> float:
        """Rotor drag-torque coefficient: torque = km * omega^2 (N m)."""
        return self.kf * POWER_COEFF / (2.0 * math.pi * THRUST_COEFF) * self.prop_diameter

    @property
    def torque_to_thrust(self) -> float:
        """km / kf (m): yaw torque per newton of rotor thrust."""
        return self.km / self.kf

    def omega_max(self, mass: float | None = None) -> float:
        """Maximum rotor speed (rad/s); fixed by the airframe's own thrust-to-weight ratio."""
        del mass  # the motors do not get stronger with a payload
        return math.sqrt(self.thrust_to_weight * self.mass * GRAVITY / (4.0 * self.kf))

    @property
    def max_thrust(self) -> float:
        """Total thrust with all motors at full speed (N)."""
        return 4.0 * self.kf * self.omega_max() ** 2

    @property
    def inertia(self) -> tuple[float, float, float]:
        """Principal moments (kg m^2) from the documented 70/30 body/motor mass split."""
        m_body, m_motors = 0.7 * self.mass, 0.3 * self.mass
        lx, ly, lz = self.body_size
        arm = self.arm_length
        ixx = m_body * (ly**2 + lz**2) / 12.0 + m_motors * arm**2 / 2.0
        iyy = m_body * (lx**2 + lz**2) / 12.0 + m_motors * arm**2 / 2.0
        izz = m_body * (lx**2 + ly**2) / 12.0 + m_motors * arm**2
        return (ixx, iyy, izz)

    @property
    def drag_quadratic(self) -> float:
        """c2 (N/(m/s)^2) so that terminal speed at max tilt is 1.1 x max_speed."""
        v = 1.1 * self.max_speed
        f = self.mass * GRAVITY * math.tan(math.radians(self.max_tilt_deg))
        return max(0.0, (f - self.drag_linear * v) / v**2)

    @property
    def collision_half_extents(self) -> tuple[float, float, float]:
        """A flat box covering body, arms and rotors (collision stays simple)."""
        half = 0.5 * self.span / math.sqrt(2.0)
        return (half, half, max(0.5 * self.body_size[2], 0.04))

    @property
    def bounding_radius(self) -> float:
        """Radius of a sphere around the whole airframe (m)."""
        return 0.5 * self.span + 0.05


def _rgba(r: float, g: float, b: float, a: float = 1.0) -> tuple[float, float, float, float]:
    return (r, g, b, a)


DRONES: dict[str, DroneSpec] = {
    # DJI Phantom 4: 1380 g, 350 mm diagonal, 9.4" props, 20 m/s (S), 6 m/s up, 4 m/s down, 42 deg (S).
    "phantom": DroneSpec(
        name="phantom", display_name="DJI Phantom", size_class="large", mass=1.38, diagonal=0.35,
        prop_diameter=0.239, body_size=(0.20, 0.15, 0.10), thrust_to_weight=2.3, motor_tau=0.035,
        max_tilt_deg=42.0, max_speed=20.0, max_climb=6.0, max_descent=4.0, max_yaw_rate_deg=250.0,
        drag_linear=0.25,
        colors={"body": _rgba(0.94, 0.94, 0.95), "arm": _rgba(0.92, 0.92, 0.93), "motor": _rgba(0.55, 0.55, 0.6),
                "rotor": _rgba(0.62, 0.63, 0.66), "stripe": _rgba(0.75, 0.62, 0.25), "legs": _rgba(0.93, 0.93, 0.94),
                "pod": _rgba(0.12, 0.12, 0.13)},
    ),
    # Generic F450-class quadrotor: 450 mm frame with 10" props (~0.70 m tip to tip), 1.5 kg.
    "quadrotor": DroneSpec(
        name="quadrotor", display_name="Quadrotor", size_class="large", mass=1.5, diagonal=0.45,
        prop_diameter=0.254, body_size=(0.14, 0.14, 0.07), thrust_to_weight=2.5, motor_tau=0.04,
        max_tilt_deg=35.0, max_speed=15.0, max_climb=5.0, max_descent=3.0, max_yaw_rate_deg=200.0,
        drag_linear=0.3,
        colors={"body": _rgba(0.18, 0.18, 0.2), "arm": _rgba(0.92, 0.92, 0.92), "arm_front": _rgba(0.82, 0.1, 0.1),
                "motor": _rgba(0.1, 0.1, 0.1), "rotor": _rgba(0.25, 0.25, 0.27), "legs": _rgba(0.1, 0.1, 0.1),
                "pod": _rgba(0.2, 0.45, 0.2)},
    ),
    # DJI Inspire 2: 3440 g, 605 mm diagonal, 15" props, 26 m/s, 6 m/s up, 4 m/s down, 40 deg.
    "inspire": DroneSpec(
        name="inspire", display_name="DJI Inspire", size_class="mid", mass=3.44, diagonal=0.605,
        prop_diameter=0.38, body_size=(0.36, 0.20, 0.12), thrust_to_weight=2.0, motor_tau=0.05,
        max_tilt_deg=40.0, max_speed=26.0, max_climb=6.0, max_descent=4.0, max_yaw_rate_deg=150.0,
        drag_linear=0.45,
        colors={"body": _rgba(0.55, 0.56, 0.58), "arm": _rgba(0.08, 0.08, 0.09), "motor": _rgba(0.3, 0.3, 0.32),
                "rotor": _rgba(0.22, 0.22, 0.24), "legs": _rgba(0.08, 0.08, 0.09), "pod": _rgba(0.35, 0.35, 0.37),
                "top": _rgba(0.85, 0.85, 0.86)},
    ),
    # DJI Mavic 2: 907 g, 354 mm diagonal, 8.7" props, 20 m/s, 5 m/s up, 3 m/s down, 35 deg.
    "mavic": DroneSpec(
        name="mavic", display_name="DJI Mavic", size_class="small", mass=0.907, diagonal=0.354,
        prop_diameter=0.22, body_size=(0.21, 0.09, 0.08), thrust_to_weight=2.3, motor_tau=0.03,
        max_tilt_deg=35.0, max_speed=20.0, max_climb=5.0, max_descent=3.0, max_yaw_rate_deg=200.0,
        drag_linear=0.18,
        colors={"body": _rgba(0.3, 0.31, 0.33), "arm": _rgba(0.27, 0.28, 0.3), "motor": _rgba(0.15, 0.15, 0.16),
                "rotor": _rgba(0.4, 0.41, 0.43), "legs": _rgba(0.2, 0.2, 0.21), "pod": _rgba(0.08, 0.08, 0.09),
                "led": _rgba(0.9, 0.15, 0.1)},
    ),
    # DJI FPV: 795 g, 245 mm diagonal, 5.3" props, 39 m/s (M mode), 15 m/s up, 10 m/s down.
    "fpv": DroneSpec(
        name="fpv", display_name="DJI FPV", size_class="small", mass=0.795, diagonal=0.245,
        prop_diameter=0.135, body_size=(0.16, 0.08, 0.07), thrust_to_weight=4.0, motor_tau=0.02,
        max_tilt_deg=60.0, max_speed=39.0, max_climb=15.0, max_descent=10.0, max_yaw_rate_deg=400.0,
        drag_linear=0.12,
        colors={"body": _rgba(0.1, 0.1, 0.11), "arm": _rgba(0.16, 0.16, 0.17), "motor": _rgba(0.35, 0.35, 0.37),
                "rotor": _rgba(0.3, 0.3, 0.32), "legs": _rgba(0.1, 0.1, 0.11), "pod": _rgba(0.05, 0.05, 0.05),
                "led": _rgba(0.1, 0.85, 0.2), "top": _rgba(0.45, 0.46, 0.48)},
    ),
    # The observer: a camera quadrotor sized for a chaser (agile, gimballed camera).
    "observer": DroneSpec(
        name="observer", display_name="Observer", size_class="large", mass=1.6, diagonal=0.45,
        prop_diameter=0.254, body_size=(0.18, 0.14, 0.09), thrust_to_weight=3.0, motor_tau=0.03,
        max_tilt_deg=40.0, max_speed=22.0, max_climb=8.0, max_descent=5.0, max_yaw_rate_deg=180.0,
        drag_linear=0.3,
        colors={"body": _rgba(0.95, 0.6, 0.1), "arm": _rgba(0.15, 0.15, 0.16), "motor": _rgba(0.2, 0.2, 0.2),
                "rotor": _rgba(0.3, 0.3, 0.32), "legs": _rgba(0.15, 0.15, 0.16), "pod": _rgba(0.1, 0.1, 0.1)},
    ),
}

TARGET_MODELS: tuple[str, ...] = ("phantom", "quadrotor", "inspire", "mavic", "fpv")
"""The five target types of SPEC §1 (the observer is not a target type)."""


def get_spec(name: str) -> DroneSpec:
    """The catalog entry ``name``; ValueError listing the known types otherwise."""
    if name not in DRONES:
        raise ValueError(f"drone model: {name!r} is not known; choose one of {sorted(DRONES)}")
    return DRONES[name]
