"""Procedural visual geometry of each drone type, as lists of coloured primitives.

The shapes are what makes the types recognisable in a camera: the Phantom's white shell
and skids, the F450 quadrotor's red/white arms, the Inspire's raised carbon arms and
hanging legs, the Mavic's long dark body with splayed arms, the FPV's compact black frame.
All parts are in the body frame (FLU, metres, origin at the centre of mass).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from cuav_env.drones.catalog import DroneSpec

RGBA = tuple[float, float, float, float]
Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class Part:
    """One visual primitive: ``kind`` is "box" (size = full extents), "cylinder" or "sphere"
    (size = (radius, length, 0)); ``euler`` orients it (roll, pitch, yaw) in the body frame."""

    kind: str
    size: Vec3
    pos: Vec3
    color: RGBA
    euler: Vec3 = (0.0, 0.0, 0.0)


def box(size: Vec3, pos: Vec3, color: RGBA, yaw: float = 0.0, pitch: float = 0.0) -> Part:
    return Part("box", size, pos, color, (0.0, pitch, yaw))


def cylinder(radius: float, length: float, pos: Vec3, color: RGBA, euler: Vec3 = (0.0, 0.0, 0.0)) -> Part:
    return Part("cylinder", (radius, length, 0.0), pos, color, euler)


def sphere(radius: float, pos: Vec3, color: RGBA) -> Part:
    return Part("sphere", (radius, 0.0, 0.0), pos, color)


def rod(a: Vec3, b: Vec3, radius: float, color: RGBA) -> Part:
    """A cylinder from point ``a`` to point ``b``."""
    dx, dy, dz = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    length = math.sqrt(dx * dx + dy * dy + dz * dz)
    yaw = math.atan2(dy, dx)
    pitch = math.atan2(math.hypot(dx, dy), dz)  # tilt of the cylinder's z axis from vertical
    mid = (0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]), 0.5 * (a[2] + b[2]))
    return cylinder(radius, length, mid, color, (0.0, pitch, yaw))


MOTOR_ANGLES = (math.pi / 4, 3 * math.pi / 4, -3 * math.pi / 4, -math.pi / 4)
"""Motor azimuths in the body frame (X layout): front-left, rear-left, rear-right, front-right."""


def motor_positions(spec: DroneSpec, z: float = 0.0) -> list[Vec3]:
    """Motor hub positions (X configuration) at height ``z``."""
    r = spec.arm_length
    return [(r * math.cos(a), r * math.sin(a), z) for a in MOTOR_ANGLES]


def _rotors(spec: DroneSpec, z_motor: float, motor_r: float, motor_h: float, hubs: list[Vec3] | None = None
            ) -> list[Part]:
    """Motors and two-blade propellers. Blades are drawn as a short-exposure camera sees
    them (frozen, at fixed angles), not as opaque discs that would hide the airframe."""
    c = spec.colors
    hubs = hubs if hubs is not None else motor_positions(spec, z_motor)
    parts = []
    chord = max(0.012, 0.09 * spec.prop_diameter)
    for i, (x, y, zm) in enumerate(hubs):
        parts.append(cylinder(motor_r, motor_h, (x, y, zm), c["motor"]))
        blade_yaw = 0.4 + 1.1 * i  # fixed, distinct angles so the four rotors do not look aligned
        parts.append(box((spec.prop_diameter, chord, 0.004), (x, y, zm + 0.5 * motor_h + 0.003), c["rotor"],
                         yaw=blade_yaw))
    return parts


def _phantom(spec: DroneSpec) -> list[Part]:
    c = spec.colors
    lx, ly, lz = spec.body_size
    parts = [box((lx, ly, 0.6 * lz), (0, 0, 0), c["body"]),
             cylinder(0.075, 0.045, (0, 0, 0.045), c["body"])]
    for a, (x, y, _) in zip(MOTOR_ANGLES, motor_positions(spec), strict=True):
        parts.append(box((spec.arm_length, 0.045, 0.035), (0.5 * x, 0.5 * y, 0.005), c["arm"], yaw=a))
        parts.append(box((0.04, 0.047, 0.037), (0.8 * x, 0.8 * y, 0.005), c["stripe"], yaw=a))
    parts += _rotors(spec, 0.035, 0.02, 0.035)
    for side in (1.0, -1.0):  # two skids
        parts.append(rod((0.05, side * 0.06, -0.03), (0.06, side * 0.09, -0.17), 0.006, c["legs"]))
        parts.append(rod((-0.05, side * 0.06, -0.03), (-0.06, side * 0.09, -0.17), 0.006, c["legs"]))
        parts.append(rod((0.11, side * 0.09, -0.17), (-0.11, side * 0.09, -0.17), 0.007, c["legs"]))
    return parts


def _phantom_pod(spec: DroneSpec) -> list[Part]:
    c = spec.colors
    return [box((0.045, 0.05, 0.03), (0.05, 0, -0.05), c["pod"]), sphere(0.028, (0.06, 0, -0.08), c["pod"])]


def _quadrotor(spec: DroneSpec) -> list[Part]:
    c = spec.colors
    lx, ly, _ = spec.body_size
    parts = [box((lx, ly, 0.006), (0, 0, 0.02), c["body"]), box((lx, ly, 0.006), (0, 0, -0.02), c["body"]),
             box((0.13, 0.045, 0.035), (0, 0, 0.042), c["pod"])]  # battery on top
    for i, (a, (x, y, _)) in enumerate(zip(MOTOR_ANGLES, motor_positions(spec), strict=True)):
        color = c["arm_front"] if i in (0, 3) else c["arm"]
        parts.append(box((spec.arm_length, 0.03, 0.022), (0.5 * x, 0.5 * y, 0.0), color, yaw=a))
        parts.append(rod((x, y, -0.01), (x, y, -0.11), 0.005, c["legs"]))
    parts += _rotors(spec, 0.025, 0.015, 0.03)
    return parts


def _inspire(spec: DroneSpec) -> list[Part]:
    c = spec.colors
    lx, ly, lz = spec.body_size
    parts = [box((lx, ly, lz), (0, 0, 0), c["body"]), box((0.8 * lx, 0.8 * ly, 0.03), (0, 0, 0.07), c["top"])]
    hubs = [(x, y, 0.13) for x, y, _ in motor_positions(spec)]
    for side in (1.0, -1.0):
        beam_y = side * abs(hubs[0][1])
        parts.append(rod((0.0, side * 0.09, 0.02), (0.0, beam_y, 0.13), 0.016, c["arm"]))  # raised arm
        parts.append(rod((hubs[0][0], beam_y, 0.13), (hubs[1][0], beam_y, 0.13), 0.014, c["arm"]))  # motor beam
        for x in (0.12, -0.12):  # legs hang from the beam, splayed outward
            parts.append(rod((x, beam_y, 0.13), (x, beam_y + side * 0.08, -0.16), 0.011, c["legs"]))
        parts.append(rod((0.16, beam_y + side * 0.08, -0.16), (-0.16, beam_y + side * 0.08, -0.16), 0.011, c["legs"]))
    parts += _rotors(spec, 0.13, 0.03, 0.04, hubs=hubs)
    return parts


def _inspire_pod(spec: DroneSpec) -> list[Part]:
    c = spec.colors
    return [rod((0.1, 0, -0.06), (0.1, 0, -0.09), 0.02, c["arm"]), box((0.08, 0.085, 0.09), (0.1, 0, -0.13), c["pod"])]


def _mavic(spec: DroneSpec) -> list[Part]:
    c = spec.colors
    lx, ly, lz = spec.body_size
    parts = [box((lx, ly, lz), (0, 0, 0), c["body"]), box((0.7 * lx, 0.9 * ly, 0.02), (-0.01, 0, 0.045), c["arm"])]
    hubs = []
    for i, (x, y, _) in enumerate(motor_positions(spec)):
        front = i in (0, 3)
        z = 0.03 if front else -0.02  # rear arms fold out lower than the front arms
        root = (0.06 if front else -0.07, math.copysign(0.04, y), z)
        parts.append(rod(root, (x, y, z), 0.011, c["arm"]))
        hubs.append((x, y, z + 0.01))
        if front:
            parts.append(sphere(0.008, (x, y, z - 0.02), c["led"]))
            parts.append(rod((x, y, z - 0.015), (x, y, z - 0.05), 0.004, c["legs"]))
    parts += _rotors(spec, 0.0, 0.014, 0.02, hubs=hubs)
    return parts


def _mavic_pod(spec: DroneSpec) -> list[Part]:
    c = spec.colors
    return [box((0.04, 0.045, 0.035), (0.115, 0, -0.03), c["pod"])]


def _fpv(spec: DroneSpec) -> list[Part]:
    c = spec.colors
    lx, ly, lz = spec.body_size
    parts = [box((lx, ly, lz), (0, 0, 0), c["body"]), box((0.8 * lx, 0.9 * ly, 0.02), (-0.01, 0, 0.042), c["top"]),
             box((0.05, 0.04, 0.03), (-0.08, 0, 0.0), c["arm"])]  # rear battery bay
    for i, (x, y, _) in enumerate(motor_positions(spec)):
        parts.append(rod((0.5 * x, 0.3 * y, 0.0), (x, y, 0.0), 0.012, c["arm"]))
        if i in (1, 2):
            parts.append(sphere(0.007, (0.8 * x, 0.8 * y, -0.012), c["led"]))
    parts += _rotors(spec, 0.015, 0.013, 0.02)
    return parts


def _fpv_pod(spec: DroneSpec) -> list[Part]:
    c = spec.colors
    return [box((0.035, 0.04, 0.035), (0.095, 0, -0.005), c["pod"])]


def _observer(spec: DroneSpec) -> list[Part]:
    c = spec.colors
    lx, ly, lz = spec.body_size
    parts = [box((lx, ly, lz), (0, 0, 0), c["body"])]
    for a, (x, y, _) in zip(MOTOR_ANGLES, motor_positions(spec), strict=True):
        parts.append(box((spec.arm_length, 0.03, 0.025), (0.5 * x, 0.5 * y, 0.0), c["arm"], yaw=a))
    parts += _rotors(spec, 0.025, 0.018, 0.03)
    for side in (1.0, -1.0):
        parts.append(rod((0.0, side * 0.05, -0.04), (0.0, side * 0.12, -0.2), 0.007, c["legs"]))
        parts.append(rod((0.12, side * 0.12, -0.2), (-0.12, side * 0.12, -0.2), 0.007, c["legs"]))
    return parts


def _observer_pod(spec: DroneSpec) -> list[Part]:
    c = spec.colors
    return [box((0.05, 0.06, 0.05), (0.07, 0, -0.07), c["pod"]), sphere(0.03, (0.08, 0, -0.1), c["pod"])]


_AIRFRAMES: dict[str, tuple[Callable[[DroneSpec], list[Part]], Callable[[DroneSpec], list[Part]]]] = {
    "phantom": (_phantom, _phantom_pod),
    "quadrotor": (_quadrotor, lambda spec: []),
    "inspire": (_inspire, _inspire_pod),
    "mavic": (_mavic, _mavic_pod),
    "fpv": (_fpv, _fpv_pod),
    "observer": (_observer, _observer_pod),
}


def airframe_parts(spec: DroneSpec, with_pod: bool = True) -> list[Part]:
    """The visual parts of ``spec``'s airframe; ``with_pod=False`` drops the camera pod
    (an attached payload box takes its place)."""
    frame, pod = _AIRFRAMES[spec.name]
    return frame(spec) + (pod(spec) if with_pod else [])


def body_bottom(spec: DroneSpec) -> float:
    """z of the underside of the central body (m, body frame): where a payload attaches."""
    return -0.5 * spec.body_size[2]
