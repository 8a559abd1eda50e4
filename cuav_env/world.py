"""The physical world of one env: its own PyBullet client, ground, drones, physics stepping.

One :class:`World` owns one ``BulletClient`` in DIRECT mode, so several envs in one
process never share state. The world is built once; a reset moves bodies, it never
rebuilds them.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import TYPE_CHECKING

import numpy as np
import pybullet as p
from pybullet_utils import bullet_client

from cuav_env.drones.catalog import DroneSpec
from cuav_env.drones.drone import Drone
from cuav_env.drones.payload import NO_PAYLOAD, Payload
from cuav_env.textures import write_ground_mesh
from cuav_env.worlds import Frustum, Scene, build_scene

if TYPE_CHECKING:
    from cuav_env.sensors.camera import Camera, CameraPose
    from perception.camera_model import Intrinsics

GROUND_HALF_SIZE = 2500.0  # m; beyond it the camera sees the horizon haze
GROUND_TILE = 25.0  # m per texture repeat


class World:
    """Physics client, ground and the drones flying in it."""

    def __init__(self, physics_hz: float = 240.0, control_every: int = 2, outer_every: int = 4,
                 world: str = "flat", seed: int = 0):
        self.bullet = bullet_client.BulletClient(connection_mode=p.DIRECT)
        self.client: int = self.bullet._client
        self.physics_dt = 1.0 / physics_hz
        self.control_every = control_every
        self.outer_every = outer_every
        self.time = 0.0
        self.drones: list[Drone] = []
        cid = self.client
        p.setGravity(0.0, 0.0, -9.81, physicsClientId=cid)
        p.setTimeStep(self.physics_dt, physicsClientId=cid)
        p.setPhysicsEngineParameter(deterministicOverlappingPairs=1, physicsClientId=cid)
        self.scene: Scene = build_scene(world, cid, seed)  # built once: a reset never rebuilds it
        self.ground_id: int | None = None  # the flat plane the camera paints per pixel (None: terrain world)
        if self.scene.flat_ground:
            self.ground_id = self._build_ground()
            self.scene.static_bodies.append(self.ground_id)
            self.scene.static_triangles += 2
        self._step = p.stepSimulation

    def _build_ground(self) -> int:
        """A flat ground drawn white: the camera paints its texture per pixel
        (:mod:`cuav_env.sensors.ground`), so ROI renders stay exact crops of the full frame."""
        cid = self.client
        mesh = write_ground_mesh(GROUND_HALF_SIZE, GROUND_TILE)
        visual = p.createVisualShape(p.GEOM_MESH, fileName=str(mesh), rgbaColor=[1, 1, 1, 1], physicsClientId=cid)
        collision = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=cid)
        return p.createMultiBody(0.0, collision, visual, physicsClientId=cid)

    def add_drone(self, spec: DroneSpec, payload: Payload = NO_PAYLOAD,
                  position: tuple[float, float, float] = (0.0, 0.0, 10.0)) -> Drone:
        """Build a drone in this world (once, at env construction)."""
        drone = Drone(self.client, spec, payload, physics_dt=self.physics_dt, control_every=self.control_every,
                      outer_every=self.outer_every, position=position)
        self.drones.append(drone)
        return drone

    @contextmanager
    def hidden(self, body_ids: Sequence[int]) -> Iterator[None]:
        """Make bodies invisible to the renderer for the duration (TinyRenderer skips shapes
        whose colour alpha is 0); colours are restored afterwards."""
        cid = self.client
        scene = self.scene
        tiles = [b for b in body_ids if scene.is_tile(b)]
        with scene.held_hidden(tiles):  # world tiles: the scene keeps them hidden through any culling
            saved = []
            for body in (b for b in body_ids if not scene.is_tile(b)):
                for shape in p.getVisualShapeData(body, physicsClientId=cid):
                    link, rgba = shape[1], shape[7]
                    saved.append((body, link, rgba))
                    p.changeVisualShape(body, link, rgbaColor=[*rgba[:3], 0.0], physicsClientId=cid)
            try:
                yield
            finally:
                for body, link, rgba in saved:
                    p.changeVisualShape(body, link, rgbaColor=list(rgba), physicsClientId=cid)

    def ground_height(self, x: float, y: float) -> float:
        """Height (m) of the ground (terrain or water) under (x, y): what is drawn and what collides."""
        return self.scene.ground_height(x, y)

    def clearance(self, x: float, y: float) -> float:
        """Height (m) of the highest thing under (x, y): ground, water, trees, rocks, buildings."""
        return self.scene.clearance(x, y)

    def lift(self, position: Sequence[float]) -> np.ndarray:
        """``position`` with its height taken as above :meth:`clearance` (spawns clear of
        terrain, trees and buildings); unchanged over the flat world."""
        x, y, z = (float(v) for v in position)
        return np.array([x, y, z + self.clearance(x, y)])

    @contextmanager
    def visible_for(self, pose: CameraPose, roi: Sequence[float], intrinsics: Intrinsics, near: float,
                    far: float) -> Iterator[None]:
        """Cull the scene for one render: tiles outside the view frustum of ``roi`` (full-res
        pixels) seen from ``pose`` are hidden, the others shown (only flipped tiles change).
        Tiles stay as culled afterwards (the next render sets them again); :meth:`show_all`
        undoes it. Use as ``camera.cull = world.visible_for``."""
        scene = self.scene
        if scene.tiles:
            scene.cull(Frustum.from_camera(pose, roi, intrinsics, near, far))
        yield

    def attach(self, camera: Camera) -> None:
        """Let ``camera`` render this world efficiently and exactly: frustum culling around
        every render, and the per-pixel ground texture when the world has a flat ground."""
        from cuav_env.sensors.ground import GroundConfig

        camera.cull = self.visible_for
        camera.ground = None if self.ground_id is None else (self.ground_id, self.scene.ground_config or GroundConfig())

    def show_all(self) -> None:
        """Draw every tile again (for renderers that do not cull)."""
        self.scene.show_all()

    def reset_time(self) -> None:
        self.time = 0.0

    def step(self, substeps: int) -> None:
        """Advance the physics by ``substeps`` steps, every drone's rotors and controller with it."""
        step, cid, drones = self._step, self.client, self.drones
        for _ in range(substeps):
            for drone in drones:
                drone.physics_step()
            step(physicsClientId=cid)
        self.time += substeps * self.physics_dt

    def close(self) -> None:
        """Disconnect the physics client (idempotent)."""
        if self.client >= 0:
            try:
                self.bullet.disconnect()  # also marks the BulletClient closed, so its __del__
            except p.error:  # cannot disconnect a later client that reuses the id
                pass
            self.client = -1
