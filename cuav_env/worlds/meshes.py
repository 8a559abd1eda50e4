"""Merged, textured triangle meshes handed straight to PyBullet (no files) and a palette.

A :class:`MeshBuilder` collects primitives (boxes, prisms, cones, crowns, rocks) in world
coordinates; :meth:`MeshBuilder.create_body` turns them into one static visual-only body
(``createVisualShape(GEOM_MESH, vertices=..., indices=..., uvs=..., normals=...)``) with one
texture. Colours come from a :class:`Palette` texture (one texel block per colour, as
``drones/mesh.py`` does) or from a repeating texture with UVs in metres.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np
import pybullet as p

from cuav_env.textures import write_png
from cuav_env.worlds.base import Scene, Tile, static_body
from cuav_env.worlds.mesh_lists import mesh_list

UV = tuple[float, float]

_PHI = (1.0 + math.sqrt(5.0)) / 2.0
_ICO_V = np.array([[-1, _PHI, 0], [1, _PHI, 0], [-1, -_PHI, 0], [1, -_PHI, 0], [0, -1, _PHI], [0, 1, _PHI],
                   [0, -1, -_PHI], [0, 1, -_PHI], [_PHI, 0, -1], [_PHI, 0, 1], [-_PHI, 0, -1], [-_PHI, 0, 1]],
                  dtype=float) / math.sqrt(1.0 + _PHI * _PHI)
_ICO_F = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4), (11, 10, 2),
          (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9), (4, 9, 5), (2, 4, 11),
          (6, 2, 10), (8, 6, 7), (9, 8, 1)]


class Palette:
    """A texture of flat colour cells; :meth:`uv` gives the texture coordinate of a colour."""

    def __init__(self, cells: int = 32, cell_px: int = 4):
        self.cells = cells
        self.cell_px = cell_px
        self._colors: list[tuple[int, int, int]] = []

    def uv(self, rgb: tuple[float, float, float]) -> UV:
        """Texture coordinate of the centre of ``rgb``'s cell (components in [0, 1])."""
        key = tuple(int(round(255 * min(1.0, max(0.0, c)))) for c in rgb)
        if key not in self._colors:
            if len(self._colors) >= self.cells**2:
                raise ValueError(f"palette colours: more than {self.cells**2} distinct colours are not allowed")
            self._colors.append(key)  # type: ignore[arg-type]
        r, c = divmod(self._colors.index(key), self.cells)  # type: ignore[arg-type]
        return (c + 0.5) / self.cells, 1.0 - (r + 0.5) / self.cells

    def image(self) -> np.ndarray:
        n, px = self.cells, self.cell_px
        img = np.zeros((n * px, n * px, 3), dtype=np.uint8)
        for k, rgb in enumerate(self._colors):
            r, c = divmod(k, n)
            img[r * px:(r + 1) * px, c * px:(c + 1) * px] = rgb
        return img

    def texture(self, client: int) -> int:
        """Load the palette as a texture (after every colour has been asked for)."""
        return p.loadTexture(str(write_png(self.image(), "palette")), physicsClientId=client)


class MeshBuilder:
    """Accumulates triangles with per-vertex normals and texture coordinates."""

    def __init__(self, tag: str = "misc") -> None:
        self.tag = tag  # what is being added now: triangles are tallied per tag
        self.tally: dict[str, int] = {}
        self._v: list[np.ndarray] = []
        self._n: list[np.ndarray] = []
        self._t: list[np.ndarray] = []
        self._f: list[np.ndarray] = []
        self._count = 0

    @property
    def triangles(self) -> int:
        return sum(len(f) for f in self._f)

    def __bool__(self) -> bool:
        return self._count > 0

    def add(self, verts: np.ndarray, norms: np.ndarray, uvs: np.ndarray, faces: np.ndarray) -> None:
        """Append raw arrays (faces index into ``verts``; counter-clockwise seen from outside)."""
        verts = np.asarray(verts, dtype=float)
        uvs = np.asarray(uvs, dtype=float)
        if uvs.ndim == 1:
            uvs = np.broadcast_to(uvs, (len(verts), 2))
        self._v.append(verts)
        self._n.append(np.asarray(norms, dtype=float))
        self._t.append(uvs)
        self._f.append(np.asarray(faces, dtype=np.int64) + self._count)
        self._count += len(verts)
        self.tally[self.tag] = self.tally.get(self.tag, 0) + len(self._f[-1])

    # --- primitives ----------------------------------------------------------------------
    def add_box(self, centre: tuple[float, float, float], size: tuple[float, float, float], yaw: float = 0.0,
                uv: UV | None = None, uv_scale: tuple[float, float] | None = None, bottom: bool = False) -> None:
        """A box (flat-shaded). ``uv``: one palette colour; else ``uv_scale = (su, sv)`` metres
        per texture repeat, walls mapped along their width and height, the roof by x, y."""
        hx, hy, hz = (0.5 * s for s in size)
        c, s = math.cos(yaw), math.sin(yaw)
        ax, ay = np.array([c, s, 0.0]), np.array([-s, c, 0.0])
        ctr = np.asarray(centre, dtype=float)
        faces_def = [(ax, ay, hx, hy, 2 * hy), (-ax, -ay, hx, hy, 2 * hy), (ay, -ax, hy, hx, 2 * hx),
                     (-ay, ax, hy, hx, 2 * hx)]
        verts, norms, uvs, faces = [], [], [], []
        for n, t, dn, dt, width in faces_def:  # walls: outward normal n, tangent t
            base = len(verts)
            o = ctr + n * dn
            for du, dz in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                verts.append(o + t * du * dt + np.array([0.0, 0.0, dz * hz]))
                norms.append(n)
                if uv is not None:
                    uvs.append(uv)
                else:
                    su, sv = uv_scale  # type: ignore[misc]
                    uvs.append(((du + 1) * 0.5 * width / su, (dz + 1) * hz / sv))
            faces += [(base, base + 1, base + 2), (base, base + 2, base + 3)]
        caps = [(1.0, True)] + ([(-1.0, False)] if bottom else [])
        for sz, up in caps:
            base = len(verts)
            for du, dv in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                pt = ctr + ax * du * hx + ay * dv * hy + np.array([0.0, 0.0, sz * hz])
                verts.append(pt)
                norms.append((0.0, 0.0, sz))
                uvs.append(uv if uv is not None else (0.03, 0.03))
            faces += ([(base, base + 1, base + 2), (base, base + 2, base + 3)] if up
                      else [(base, base + 2, base + 1), (base, base + 3, base + 2)])
        self.add(np.array(verts), np.array(norms), np.array(uvs), np.array(faces))

    def add_prism(self, base: tuple[float, float, float], radius: float, height: float, segments: int, uv: UV,
                  top_radius: float | None = None, phase: float = 0.0) -> None:
        """A vertical prism or frustum (trunk), smooth-shaded sides, no caps."""
        r1 = radius if top_radius is None else top_radius
        a = phase + 2 * math.pi * np.arange(segments) / segments
        c, s = np.cos(a), np.sin(a)
        bx, by, bz = base
        lower = np.stack([bx + radius * c, by + radius * s, np.full(segments, bz)], 1)
        upper = np.stack([bx + r1 * c, by + r1 * s, np.full(segments, bz + height)], 1)
        norms = np.stack([c, s, np.zeros(segments)], 1)
        i = np.arange(segments)
        j = (i + 1) % segments
        faces = np.concatenate([np.stack([i, j, j + segments], 1), np.stack([i, j + segments, i + segments], 1)])
        self.add(np.vstack([lower, upper]), np.vstack([norms, norms]), np.asarray(uv), faces)

    def add_cone(self, base: tuple[float, float, float], radius: float, height: float, segments: int, uv: UV,
                 phase: float = 0.0, cap: bool = True) -> None:
        """A vertical cone (conifer layer) with a bottom cap, smooth-shaded."""
        a = phase + 2 * math.pi * np.arange(segments) / segments
        c, s = np.cos(a), np.sin(a)
        bx, by, bz = base
        ring = np.stack([bx + radius * c, by + radius * s, np.full(segments, bz)], 1)
        slope = radius / height
        norms = np.stack([c, s, np.full(segments, slope)], 1) / math.sqrt(1 + slope * slope)
        apex = np.array([[bx, by, bz + height]])
        i = np.arange(segments)
        j = (i + 1) % segments
        faces = [np.stack([i, j, np.full(segments, segments)], 1)]
        verts, nrm = [ring, apex], [norms, [[0.0, 0.0, 1.0]]]
        if cap:
            verts.append(np.array([[bx, by, bz]]))
            nrm.append([[0.0, 0.0, -1.0]])
            faces.append(np.stack([j, i, np.full(segments, segments + 1)], 1))
        self.add(np.vstack(verts), np.vstack(nrm), np.asarray(uv), np.concatenate(faces))

    def add_blob(self, centre: tuple[float, float, float], radii: tuple[float, float, float], uv: UV,
                 rng: np.random.Generator, roughness: float = 0.12, flat: bool = False) -> None:
        """A lumpy icosahedron (tree crown, or a rock with ``flat=True``): 20 triangles."""
        v = _ICO_V * (1.0 + roughness * rng.uniform(-1.0, 1.0, (12, 1)))
        yaw = rng.uniform(0, 2 * math.pi)
        c, s = math.cos(yaw), math.sin(yaw)
        rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
        pts = (v * np.asarray(radii)) @ rot.T + np.asarray(centre)
        faces = np.array(_ICO_F)
        if flat:  # one normal per face: faceted stone
            tri = pts[faces]
            n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
            n /= np.linalg.norm(n, axis=1, keepdims=True)
            self.add(tri.reshape(-1, 3), np.repeat(n, 3, axis=0), np.asarray(uv), np.arange(60).reshape(20, 3))
        else:
            n = (_ICO_V / np.asarray(radii)) @ rot.T  # ellipsoid normals
            n /= np.linalg.norm(n, axis=1, keepdims=True)
            self.add(pts, n, np.asarray(uv), faces)

    def add_flat(self, outline: np.ndarray, z: float, uv: UV, centre: tuple[float, float] | None = None) -> None:
        """A horizontal polygon at height ``z`` facing up: a fan around ``centre`` (default
        the first corner), so ``outline`` (N, 2, counter-clockwise) must be star-shaped
        around it."""
        pts = np.asarray(outline, dtype=float)
        n = len(pts)
        if centre is None:
            verts = np.column_stack([pts, np.full(n, z)])
            faces = np.array([(0, k, k + 1) for k in range(1, n - 1)])
        else:
            verts = np.vstack([[*centre, z], np.column_stack([pts, np.full(n, z)])])
            faces = np.array([(0, 1 + k, 1 + (k + 1) % n) for k in range(n)])
        self.add(verts, np.tile([0.0, 0.0, 1.0], (len(verts), 1)), np.asarray(uv), faces)

    def add_strip(self, a: tuple[float, float], b: tuple[float, float], width: float, z: float, uv: UV) -> None:
        """A horizontal band of ``width`` from point ``a`` to ``b`` (a path, a road)."""
        d = np.asarray(b, dtype=float) - np.asarray(a, dtype=float)
        length = float(np.hypot(*d))
        if length < 1e-9:
            return
        n = np.array([-d[1], d[0]]) / length * (width / 2)
        pa, pb = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        self.add_flat(np.array([pa - n, pb - n, pb + n, pa + n]), z, uv)

    # --- output --------------------------------------------------------------------------
    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(vertices, normals, uvs, triangle indices) of everything added."""
        return (np.vstack(self._v), np.vstack(self._n), np.vstack(self._t), np.vstack(self._f))

    def create_body(self, client: int, texture: int, rgba: tuple[float, float, float, float] = (1, 1, 1, 1)
                    ) -> tuple[int, tuple, tuple, int]:
        """One static visual-only body; returns (body id, box lo, box hi, triangles)."""
        v, n, t, f = self.arrays()
        shape = p.createVisualShape(p.GEOM_MESH, vertices=mesh_list(v), indices=mesh_list(f.ravel()),
                                    uvs=mesh_list(t), normals=mesh_list(n), rgbaColor=list(rgba),
                                    physicsClientId=client)
        body = static_body(client, -1, shape)
        p.changeVisualShape(body, -1, textureUniqueId=texture, rgbaColor=list(rgba), physicsClientId=client)
        return body, tuple(v.min(axis=0).tolist()), tuple(v.max(axis=0).tolist()), len(f)


def add_tiles(scene: Scene, builders: Iterable[MeshBuilder], texture: int, kind: str,
              rgba: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)) -> None:
    """Turn each non-empty builder into one cullable tile of ``scene``."""
    for mb in builders:
        if mb:
            body, lo, hi, tris = mb.create_body(scene.client, texture, rgba)
            scene.tiles.append(Tile(body, lo, hi, tris, kind, rgba, tuple(sorted(mb.tally.items()))))
