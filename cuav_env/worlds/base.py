"""What every world shares: tiles, frustum culling, ground height and obstacle clearance.

A world is built once into a :class:`Scene`: a set of *tiles* (one PyBullet body each, a
merged mesh with one texture) plus always-drawn bodies (the ground out to the horizon).
TinyRenderer processes every triangle of every drawn body even for a tiny region of interest
but skips bodies whose colour alpha is 0, so before each render :meth:`Scene.cull` hides the
tiles whose bounding box cannot meet that render's view frustum (an exact separating-axis
test of the box against the frustum pyramid) and shows the others. Only tiles whose
visibility flips are touched: the state stays as the last render left it (call
:meth:`Scene.show_all` before handing the client to a renderer that does not cull).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import pybullet as p

from cuav_env.worlds.mesh_lists import mesh_list
from cuav_env.worlds.obstacles import ObstacleMap

if TYPE_CHECKING:
    from cuav_env.sensors.camera import Lighting
    from cuav_env.sensors.ground import GroundConfig
    from cuav_env.sensors.sky import SkyConfig


@dataclass(frozen=True)
class Tile:
    """One cullable body: its axis-aligned bounding box (world, m) and colour."""

    body: int
    lo: tuple[float, float, float]
    hi: tuple[float, float, float]
    triangles: int
    kind: str  # "ground", "objects", "buildings", "water", ...
    rgba: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    tally: tuple[tuple[str, int], ...] = ()  # triangles per content tag ("terrain", "trees", ...)


_BOX_AXES = np.eye(3)
_CROSS_INDEX = np.array([3, 2, 1, 2, 3, 0, 1, 0, 3])  # into (ex, ey, ez, 0): e x X, e x Y, e x Z
_CROSS_SIGN = np.array([1.0, 1.0, -1.0, -1.0, 1.0, 1.0, 1.0, -1.0, 1.0])
_ASLEEP = p.ACTIVATION_STATE_SLEEP + p.ACTIVATION_STATE_DISABLE_WAKEUP


def static_body(client: int, collision: int, visual: int) -> int:
    """A fixed body that costs the physics step (almost) nothing: a static rigid body
    (maximal coordinates; a fixed-base multibody is stepped by the solver) put to sleep
    for good. Measured on 400 bodies: ~100 us per step as multibodies, 6.5 us like this."""
    body = p.createMultiBody(0.0, collision, visual, useMaximalCoordinates=True, physicsClientId=client)
    p.changeDynamics(body, -1, activationState=_ASLEEP, physicsClientId=client)
    return body


class Frustum:
    """The view volume of one render: a pyramid from the camera centre through the corners
    of the region of interest (padded by ``pad_px``) out to the far plane, with the
    separating axes of a box test. (Built once per render: kept to a few numpy calls.)"""

    def __init__(self, position: np.ndarray, rotation: np.ndarray, roi: Sequence[float],
                 intrinsics: Sequence[float], near: float, far: float, pad_px: float = 1.0):
        fx, fy, cx, cy = (float(v) for v in intrinsics)
        x0, y0, x1, y1 = (float(v) for v in roi)
        if not (fx > 0 and fy > 0 and x1 > x0 and y1 > y0 and far > near > 0):
            raise ValueError(f"frustum: roi={tuple(roi)!r}, intrinsics={tuple(intrinsics)!r}, near={near!r}, "
                             f"far={far!r} not allowed; need fx, fy > 0, x0 < x1, y0 < y1, 0 < near < far")
        R = np.asarray(rotation, dtype=float)
        a0, a1 = (x0 - pad_px - cx) / fx, (x1 + pad_px - cx) / fx
        b0, b1 = (y0 - pad_px - cy) / fy, (y1 + pad_px - cy) / fy
        # camera frame: corner rays (a, b, 1), side normals (cross products of neighbouring
        # rays), the far face's normal and the two directions of the far rectangle's edges
        cam = np.array([[a0, b0, 1.0], [a1, b0, 1.0], [a1, b1, 1.0], [a0, b1, 1.0],
                        [0.0, a1 - a0, b0 * (a0 - a1)], [b1 - b0, 0.0, a1 * (b0 - b1)],
                        [0.0, a0 - a1, b1 * (a1 - a0)], [b0 - b1, 0.0, a0 * (b1 - b0)], [0.0, 0.0, 1.0],
                        [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]) @ R.T
        corners = cam[:4]
        self.vertices = np.vstack([position, np.asarray(position, dtype=float) + (1.01 * far) * corners])
        # separating axes: box faces, frustum faces, and each frustum edge direction crossed
        # with each box axis (e x X = (0, ez, -ey), e x Y = (-ez, 0, ex), e x Z = (ey, -ex, 0))
        self._edges = cam[[0, 1, 2, 3, 9, 10]]
        self._faces = self._prepare(np.vstack([_BOX_AXES, cam[4:9]]))  # decisive for most boxes: tested on all
        self._cross: tuple | None = None  # the edge x edge axes, built only when some box passes the faces

    def _prepare(self, axes: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For a stacked (N, 6) box matrix [centre | half]: one product gives the centre's
        projection and the box's radius on every axis; with the frustum's interval mid and
        half width a box is apart on an axis when |c - mid| > r + half width."""
        k = len(axes)
        axes = axes / np.maximum(np.sqrt((axes * axes).sum(axis=1, keepdims=True)), 1e-12)  # zero axes stay 0
        proj = self.vertices @ axes.T
        lo, hi = proj.min(axis=0), proj.max(axis=0)
        m = np.zeros((6, 2 * k))
        m[:3, :k] = axes.T
        m[3:, k:] = np.abs(axes).T
        return m, 0.5 * (lo + hi), 0.5 * (hi - lo)

    @classmethod
    def from_camera(cls, pose: Any, roi: Sequence[float], intrinsics: Any, near: float, far: float) -> Frustum:
        """From a :class:`~cuav_env.sensors.camera.CameraPose` and
        :class:`~perception.camera_model.Intrinsics` (or a tuple ``(fx, fy, cx, cy)``)."""
        k = intrinsics
        intr = (k.fx, k.fy, k.cx, k.cy) if hasattr(k, "fx") else tuple(k)
        return cls(pose.position, pose.rotation, roi, intr, near, far)

    @staticmethod
    def _apart(axes: tuple, boxes: np.ndarray, eps: float) -> np.ndarray:
        m, mid, half = axes
        k = len(mid)
        cr = boxes @ m
        return (np.abs(cr[:, :k] - mid) - cr[:, k:] > half + eps).any(axis=1)

    def intersects(self, centres: np.ndarray, halves: np.ndarray, eps: float = 0.01) -> np.ndarray:
        """Which boxes (centres and half sizes, (N, 3) each) meet the frustum: an exact
        separating-axis test (box faces, frustum faces, edge-edge cross products)."""
        return self.intersects_boxes(np.hstack([centres, halves]), eps)

    def intersects_boxes(self, boxes: np.ndarray, eps: float = 0.01) -> np.ndarray:
        """:meth:`intersects` for boxes stacked as (N, 6) rows [centre, half size]."""
        out = ~self._apart(self._faces, boxes, eps)
        idx = np.flatnonzero(out)
        if len(idx):
            if self._cross is None:
                e0 = np.hstack([self._edges, np.zeros((6, 1))])
                self._cross = self._prepare((e0[:, _CROSS_INDEX] * _CROSS_SIGN).reshape(-1, 3))
            out[idx] = ~self._apart(self._cross, boxes[idx], eps)
        return out


@dataclass
class Scene:
    """A built world: its tiles, ground, obstacles and default sun."""

    name: str
    client: int
    seed: int
    height_fn: Callable[[float, float], float] | None = None  # exact ground height; None = flat at 0
    terrain: Any = None  # the world's terrain model, if any (landscape: LandscapeTerrain: lake, grids)
    obstacles: ObstacleMap = field(default_factory=ObstacleMap)
    sun_azimuth_deg: float = 135.0
    sun_elevation_deg: float = 40.0
    flat_ground: bool = False  # the World adds its flat ground plane at z = 0 (painted per pixel by the camera)
    ground_config: GroundConfig | None = None  # colours of that plane; None = the camera's default
    static_bodies: list[int] = field(default_factory=list)  # always drawn (ground out to the horizon)
    collision_bodies: list[int] = field(default_factory=list)
    static_triangles: int = 0
    tiles: list[Tile] = field(default_factory=list)

    def finalize(self) -> None:
        """Index the tiles for culling (call once, after the last tile is added)."""
        n = len(self.tiles)
        lo = np.array([t.lo for t in self.tiles], dtype=float).reshape(n, 3)
        hi = np.array([t.hi for t in self.tiles], dtype=float).reshape(n, 3)
        self._boxes = np.hstack([0.5 * (lo + hi), 0.5 * (hi - lo)])  # rows: centre, half size
        self._shown = np.ones(n, dtype=bool)
        self._held = np.zeros(n, dtype=bool)
        self._index = {t.body: i for i, t in enumerate(self.tiles)}

    def add_mesh_collider(self, vertices: np.ndarray, faces: np.ndarray) -> int:
        """A static collision-only triangle mesh (concave). Unlike primitive collision shapes
        without a visual, PyBullet does not draw it, and one body for many triangles keeps
        the body count (which every render pays for) low."""
        cid = self.client
        shape = p.createCollisionShape(p.GEOM_MESH, vertices=mesh_list(np.asarray(vertices, dtype=float)),
                                       indices=mesh_list(np.asarray(faces, dtype=np.int64).ravel()),
                                       physicsClientId=cid)
        body = static_body(cid, shape, -1)
        self.collision_bodies.append(body)
        return body

    # --- geometry queries ----------------------------------------------------------------
    def ground_height(self, x: float, y: float) -> float:
        """Height (m) of the rendered and colliding ground surface under (x, y)."""
        return 0.0 if self.height_fn is None else float(self.height_fn(x, y))

    def clearance(self, x: float, y: float) -> float:
        """Height (m) of the highest thing under (x, y): ground, water, trees, rocks, buildings."""
        return max(self.ground_height(x, y), self.obstacles.top(x, y))

    def sky_config(self, base: SkyConfig | None = None) -> SkyConfig:
        """``base`` (a :class:`~cuav_env.sensors.sky.SkyConfig`, default preset ``"cloudy"``)
        with this world's sun azimuth and elevation."""
        from cuav_env.sensors.sky import SkyConfig

        sky = base if base is not None else SkyConfig.preset("cloudy")
        return sky.replace(sun_azimuth_deg=self.sun_azimuth_deg, sun_elevation_deg=self.sun_elevation_deg)

    def lighting(self, sky: SkyConfig | None = None) -> Lighting:
        """A :class:`~cuav_env.sensors.camera.Lighting` whose direction is the sky's sun
        (:func:`~cuav_env.sensors.sky.sun_direction` of ``sky``, default :meth:`sky_config`)."""
        from cuav_env.sensors.camera import Lighting
        from cuav_env.sensors.sky import sun_direction

        sun = sun_direction(sky if sky is not None else self.sky_config())
        return Lighting(direction=tuple(float(v) for v in sun))

    @property
    def triangles(self) -> int:
        """Triangles drawn when nothing is culled."""
        return self.static_triangles + sum(t.triangles for t in self.tiles)

    def triangles_by_kind(self) -> dict[str, int]:
        """Triangle counts per content (``static`` = the always-drawn bodies)."""
        out: dict[str, int] = {"static": self.static_triangles}
        for t in self.tiles:
            for tag, n in t.tally or ((t.kind, t.triangles),):
                out[tag] = out.get(tag, 0) + n
        return out

    # --- culling -------------------------------------------------------------------------
    def _apply(self, want: np.ndarray) -> None:
        cid = self.client
        for i in np.flatnonzero(want != self._shown).tolist():
            tile = self.tiles[i]
            r, g, b, a = tile.rgba
            p.changeVisualShape(tile.body, -1, rgbaColor=[r, g, b, a if want[i] else 0.0], physicsClientId=cid)
        self._shown = want

    def visible_mask(self, frustum: Frustum) -> np.ndarray:
        """Which tiles a render through ``frustum`` needs (ignores held tiles)."""
        if not self.tiles:
            return np.zeros(0, dtype=bool)
        return frustum.intersects_boxes(self._boxes)

    def cull(self, frustum: Frustum) -> int:
        """Show exactly the tiles that meet ``frustum`` (and are not held hidden); returns how
        many tiles are hidden. Only tiles whose visibility changes are touched."""
        if not self.tiles:
            return 0
        want = self.visible_mask(frustum) & ~self._held
        self._apply(want)
        return int(len(want) - want.sum())

    def show_all(self) -> None:
        """Undo culling: every tile drawn again (held tiles stay hidden)."""
        if self.tiles:
            self._apply(~self._held)

    @property
    def hidden_count(self) -> int:
        """Tiles hidden right now."""
        return int(len(self.tiles) - self._shown.sum()) if self.tiles else 0

    def is_tile(self, body: int) -> bool:
        return body in self._index

    @contextmanager
    def held_hidden(self, bodies: Sequence[int]) -> Iterator[None]:
        """Keep these tiles hidden, whatever the frustum, for the duration."""
        idx = [self._index[b] for b in bodies if b in self._index]
        before = self._held.copy()
        self._held[idx] = True
        self._apply(self._shown & ~self._held)
        try:
            yield
        finally:
            self._held = before  # released tiles stay hidden until a render needs them

