"""Buildings as flat-coloured meshes: walls in floor bands (spandrel, then glass), a roof with
a parapet and rooftop plant, optionally a setback upper part; and parked cars.

Windows are geometry, not a texture: TinyRenderer samples textures at the nearest texel with
float32 texture coordinates that can round differently in an ROI render than in the full
frame; a flat colour per face cannot. A floor costs 16 triangles (4 walls x 2 bands); glass
towers have one glass band per two floors.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cuav_env.worlds.meshes import MeshBuilder, Palette
from cuav_env.worlds.obstacles import ObstacleMap

RGB = tuple[float, float, float]

# wall, glass, roof colours of the facade styles
STYLES: dict[str, tuple[RGB, RGB, RGB]] = {
    "brick": ((0.55, 0.31, 0.23), (0.20, 0.24, 0.29), (0.36, 0.34, 0.33)),
    "stone": ((0.76, 0.70, 0.60), (0.24, 0.29, 0.34), (0.50, 0.49, 0.47)),
    "concrete": ((0.80, 0.80, 0.78), (0.27, 0.33, 0.40), (0.56, 0.56, 0.56)),
    "glass": ((0.62, 0.66, 0.70), (0.26, 0.38, 0.48), (0.42, 0.44, 0.46)),
    "dark_glass": ((0.30, 0.32, 0.35), (0.16, 0.21, 0.27), (0.30, 0.31, 0.33)),
    "plaster": ((0.86, 0.80, 0.66), (0.22, 0.27, 0.31), (0.52, 0.40, 0.34)),
}
CAR_COLORS: tuple[RGB, ...] = ((0.85, 0.85, 0.86), (0.12, 0.12, 0.13), (0.45, 0.46, 0.48), (0.62, 0.10, 0.10),
                               (0.15, 0.25, 0.50), (0.70, 0.70, 0.72), (0.30, 0.32, 0.30))


@dataclass(frozen=True)
class Building:
    """A rectangular building: centre, footprint (m), yaw, floors, style name."""

    x: float
    y: float
    width: float
    depth: float
    yaw: float
    floors: int
    style: str
    floor_height: float = 3.3
    glass_share: float = 0.62  # of each floor's height

    @property
    def height(self) -> float:
        return self.floors * self.floor_height


def _wall_band(mb: MeshBuilder, c: np.ndarray, ax: np.ndarray, ay: np.ndarray, hx: float, hy: float,
               z0: float, z1: float, uv: tuple[float, float]) -> None:
    """The four walls of a box between heights z0 and z1 (outward normals, flat)."""
    corners = [c + ax * sx * hx + ay * sy * hy for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    verts, norms, faces = [], [], []
    for k in range(4):
        a, b = corners[k], corners[(k + 1) % 4]
        edge = b - a
        n = np.array([edge[1], -edge[0], 0.0]) / math.hypot(edge[0], edge[1])
        base = len(verts)
        verts += [(a[0], a[1], z0), (b[0], b[1], z0), (b[0], b[1], z1), (a[0], a[1], z1)]
        norms += [n] * 4
        faces += [(base, base + 1, base + 2), (base, base + 2, base + 3)]
    mb.add(np.array(verts), np.array(norms), np.asarray(uv), np.array(faces))


def add_building(mb: MeshBuilder, pal: Palette, b: Building, rng: np.random.Generator) -> float:
    """Append a building's triangles; returns its top height (m)."""
    wall, glass, roof = STYLES[b.style]
    shade = (0.9, 0.95, 1.0, 1.05)[int(rng.integers(0, 4))]
    wall_uv = pal.uv(tuple(min(1.0, v * shade) for v in wall))
    glass_uv = pal.uv(glass)
    c, s = math.cos(b.yaw), math.sin(b.yaw)
    ax, ay = np.array([c, s, 0.0]), np.array([-s, c, 0.0])
    centre = np.array([b.x, b.y, 0.0])
    parts = [(b.width / 2, b.depth / 2, 0, b.floors)]
    if b.floors >= 12 and rng.random() < 0.5:  # setback upper part
        split = int(b.floors * rng.uniform(0.4, 0.7))
        parts = [(b.width / 2, b.depth / 2, 0, split),
                 (b.width * rng.uniform(0.3, 0.4), b.depth * rng.uniform(0.3, 0.4), split, b.floors)]
    fh = b.floor_height
    step = 2 if b.style in ("glass", "dark_glass") else 1  # curtain walls: one band per two floors
    for hx, hy, f0, f1 in parts:
        f = f0
        while f < f1:
            z = f * fh
            if f == 0:  # plinth and shop windows
                _wall_band(mb, centre, ax, ay, hx, hy, 0.0, 0.6, wall_uv)
                _wall_band(mb, centre, ax, ay, hx, hy, 0.6, fh - 0.4, glass_uv)
                _wall_band(mb, centre, ax, ay, hx, hy, fh - 0.4, fh, wall_uv)
                f += 1
                continue
            n = min(step, f1 - f)
            spandrel = fh * (1 - b.glass_share)
            _wall_band(mb, centre, ax, ay, hx, hy, z, z + spandrel, wall_uv)
            _wall_band(mb, centre, ax, ay, hx, hy, z + spandrel, z + n * fh, glass_uv)
            f += n
        top = f1 * fh
        _wall_band(mb, centre, ax, ay, hx, hy, top, top + 0.9, wall_uv)  # parapet
        mb.add_box((b.x, b.y, top + 0.15), (2 * hx - 0.5, 2 * hy - 0.5, 0.3), b.yaw, uv=pal.uv(roof))
    roof_top = b.floors * fh + 0.9
    for _ in range(int(rng.integers(1, 4))):  # rooftop plant: AC units, stair house
        hx, hy = parts[-1][0], parts[-1][1]
        u, v = rng.uniform(-0.6, 0.6) * hx, rng.uniform(-0.6, 0.6) * hy
        size = (rng.uniform(2.0, 5.0), rng.uniform(2.0, 5.0), rng.uniform(1.2, 3.0))
        px, py = b.x + c * u - s * v, b.y + s * u + c * v
        mb.add_box((px, py, b.floors * fh + size[2] / 2), size, b.yaw, uv=pal.uv((0.62, 0.62, 0.60)))
        roof_top = max(roof_top, b.floors * fh + size[2])
    return roof_top


def add_car(mb: MeshBuilder, pal: Palette, x: float, y: float, z: float, yaw: float,
            rng: np.random.Generator) -> tuple[float, float]:
    """A parked car (two boxes, 20 triangles); returns (half length, top z)."""
    color = CAR_COLORS[int(rng.integers(0, len(CAR_COLORS)))]
    length, width = rng.uniform(4.0, 4.8), rng.uniform(1.7, 1.9)
    mb.add_box((x, y, z + 0.45), (length, width, 0.6), yaw, uv=pal.uv(color))
    c, s = math.cos(yaw), math.sin(yaw)
    off = -0.1 * length
    mb.add_box((x + c * off, y + s * off, z + 1.0), (0.5 * length, 0.92 * width, 0.5), yaw,
               uv=pal.uv((0.16, 0.19, 0.22)))
    return length / 2, z + 1.25


def register_building(obstacles: ObstacleMap, b: Building, top: float) -> None:
    obstacles.add_box(b.x, b.y, b.width / 2, b.depth / 2, b.yaw, top)
