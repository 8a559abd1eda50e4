"""Builds a drone as a PyBullet multibody: detailed visual shapes, one simple collision box.

The base carries every airframe part in one visual shape array (one body, one draw call
list). An attached payload is a box in the same array (and its mass and inertia are added
to the base). A hanging payload is a child link on a spherical joint at the body's
underside: a thin tether and the box, free to swing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pybullet as p

from cuav_env.drones.catalog import DroneSpec
from cuav_env.drones.mesh import write_mesh
from cuav_env.drones.payload import NO_PAYLOAD, Payload
from cuav_env.drones.visuals import Part, airframe_parts, body_bottom, box, cylinder

TETHER_COLOR = (0.08, 0.08, 0.08, 1.0)
TETHER_JOINT_DAMPING = 0.002  # N m s/rad: a light swing damping (air drag on the box and tether)


@dataclass(frozen=True)
class BuiltDrone:
    """Handles of a drone built in one physics client."""

    body_id: int
    payload_link: int  # -1 when there is no hanging link
    mass: float  # all-up mass (kg), payload included
    inertia: tuple[float, float, float]  # base principal moments (kg m^2)
    extent_points: tuple[tuple[float, float, float], ...]  # body-frame points bounding the visuals
    # the payload box: (link, centre in that link's frame, size); link -1 is the base; None: no payload
    payload_box: tuple[int, tuple[float, float, float], tuple[float, float, float]] | None = None

    @property
    def extent_array(self) -> np.ndarray:
        """``extent_points`` as a read-only (N, 3) array."""
        arr = self.__dict__.get("_extent_array")
        if arr is None:
            arr = np.array(self.extent_points, dtype=float)
            arr.setflags(write=False)
            object.__setattr__(self, "_extent_array", arr)
        return arr


def _visual_shape(client: int, parts: list[Part]) -> int:
    """One textured mesh visual shape holding all ``parts``."""
    obj, png, _ = write_mesh(parts)
    return p.createVisualShape(p.GEOM_MESH, fileName=str(obj), rgbaColor=[1, 1, 1, 1], physicsClientId=client)


def _apply_texture(client: int, body: int, link: int, parts: list[Part]) -> None:
    _, png, _ = write_mesh(parts)
    tex = p.loadTexture(str(png), physicsClientId=client)
    p.changeVisualShape(body, link, textureUniqueId=tex, rgbaColor=[1, 1, 1, 1], physicsClientId=client)


def _part_corners(part: Part) -> list[tuple[float, float, float]]:
    """Points bounding one part (conservative for rotated cylinders), body frame."""
    if part.kind == "box":
        hx, hy, hz = (0.5 * s for s in part.size)
    elif part.kind == "sphere":
        hx = hy = hz = part.size[0]
    else:
        r, half_len = part.size[0], 0.5 * part.size[1]
        # a rotated cylinder: bound by its end-cap centres +- radius (good enough for boxes)
        roll, pitch, yaw = part.euler
        ax = (math.sin(pitch) * math.cos(yaw), math.sin(pitch) * math.sin(yaw), math.cos(pitch))
        pts = []
        for s in (-1.0, 1.0):
            cxp = part.pos[0] + s * half_len * ax[0]
            cyp = part.pos[1] + s * half_len * ax[1]
            czp = part.pos[2] + s * half_len * ax[2]
            for dx, dy, dz in ((r, 0, 0), (-r, 0, 0), (0, r, 0), (0, -r, 0), (0, 0, r), (0, 0, -r)):
                pts.append((cxp + dx, cyp + dy, czp + dz))
        return pts
    cy, sy = math.cos(part.euler[2]), math.sin(part.euler[2])
    pts = []
    for dx in (-hx, hx):
        for dy in (-hy, hy):
            for dz in (-hz, hz):
                pts.append((part.pos[0] + cy * dx - sy * dy, part.pos[1] + sy * dx + cy * dy, part.pos[2] + dz))
    return pts


def _bounding_points(parts: list[Part]) -> tuple[tuple[float, float, float], ...]:
    """The 8 corners of the axis-aligned body-frame box around all parts."""
    pts = [pt for part in parts for pt in _part_corners(part)]
    lo = [min(pt[i] for pt in pts) for i in range(3)]
    hi = [max(pt[i] for pt in pts) for i in range(3)]
    return tuple((x, y, z) for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2]))


def build_drone(client: int, spec: DroneSpec, payload: Payload = NO_PAYLOAD,
                position: tuple[float, float, float] = (0.0, 0.0, 1.0)) -> BuiltDrone:
    """Create ``spec`` with ``payload`` in physics client ``client`` at ``position``."""
    color = (*payload.color, 1.0)
    parts = airframe_parts(spec, with_pod=payload.kind != "attached")
    mass = spec.mass
    ixx, iyy, izz = spec.inertia
    z_bottom = body_bottom(spec)
    if payload.kind == "attached":
        sx, sy, sz = payload.size
        z_box = z_bottom - 0.5 * sz
        parts.append(box(payload.size, (0.0, 0.0, z_box), color))
        m = payload.mass
        # box about its own centre, then parallel axis to the body origin
        ixx += m * (sy**2 + sz**2) / 12.0 + m * z_box**2
        iyy += m * (sx**2 + sz**2) / 12.0 + m * z_box**2
        izz += m * (sx**2 + sy**2) / 12.0
        mass += m
    visual = _visual_shape(client, parts)
    collision = p.createCollisionShape(p.GEOM_BOX, halfExtents=spec.collision_half_extents, physicsClientId=client)
    extent_parts = list(parts)

    link_kwargs = {}
    payload_link = -1
    payload_box = None
    if payload.kind == "attached":
        payload_box = (-1, (0.0, 0.0, z_box), tuple(payload.size))
    if payload.kind == "hanging":
        length = payload.tether_length
        sz = payload.size[2]
        # the link frame sits at the joint; its inertial frame at the box centre. Visual
        # shapes are placed in the link frame.
        box_centre = -(length + 0.5 * sz)
        tether = cylinder(0.004, length, (0.0, 0.0, -0.5 * length), TETHER_COLOR)
        link_parts = [box(payload.size, (0.0, 0.0, box_centre), color), tether]
        link_visual = _visual_shape(client, link_parts)
        link_collision = p.createCollisionShape(p.GEOM_BOX, halfExtents=[0.5 * s for s in payload.size],
                                                physicsClientId=client)
        link_kwargs = dict(
            linkMasses=[payload.mass], linkCollisionShapeIndices=[link_collision],
            linkVisualShapeIndices=[link_visual], linkPositions=[[0.0, 0.0, z_bottom]],
            linkOrientations=[[0, 0, 0, 1]], linkInertialFramePositions=[[0.0, 0.0, box_centre]],
            linkInertialFrameOrientations=[[0, 0, 0, 1]], linkParentIndices=[0],
            linkJointTypes=[p.JOINT_SPHERICAL], linkJointAxis=[[0, 0, 1]],
        )
        payload_link = 0
        payload_box = (payload_link, (0.0, 0.0, box_centre), tuple(payload.size))
        extent_parts.append(box(payload.size, (0.0, 0.0, z_bottom + box_centre), color))
        mass += payload.mass

    body = p.createMultiBody(
        baseMass=mass if payload.kind != "hanging" else spec.mass,
        baseCollisionShapeIndex=collision, baseVisualShapeIndex=visual,
        basePosition=list(position), baseOrientation=[0, 0, 0, 1],
        physicsClientId=client, **link_kwargs,
    )
    _apply_texture(client, body, -1, parts)
    if payload_link >= 0:
        _apply_texture(client, body, payload_link, link_parts)
    p.changeDynamics(body, -1, localInertiaDiagonal=[ixx, iyy, izz], linearDamping=0.0, angularDamping=0.0,
                     physicsClientId=client)
    if payload_link >= 0:
        p.changeDynamics(body, payload_link, linearDamping=0.0, angularDamping=0.0,
                         jointDamping=TETHER_JOINT_DAMPING, physicsClientId=client)
        # free swing: no joint motor holding the tether
        p.setJointMotorControlMultiDof(body, payload_link, p.POSITION_CONTROL, targetPosition=[0, 0, 0, 1],
                                       targetVelocity=[0, 0, 0], force=[0, 0, 0], physicsClientId=client)
        p.setCollisionFilterPair(body, body, -1, payload_link, 0, physicsClientId=client)
    return BuiltDrone(body_id=body, payload_link=payload_link, mass=mass, inertia=(ixx, iyy, izz),
                      extent_points=_bounding_points(extent_parts), payload_box=payload_box)
