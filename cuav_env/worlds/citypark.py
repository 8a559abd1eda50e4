"""The "citypark" world: a 300 m park (lawns, paths, a pond, a plaza with a fountain, trees)
in the middle of a street grid of city blocks with buildings, street trees and parked cars,
and a far skyline.

The ground is the World's flat plane at z = 0 (lawn, painted per pixel by the camera);
streets, pavements, paths and water are thin flat-coloured decals a few cm above it, so
``ground_height`` is 0 everywhere (the plane, which is also what collides).
"""

from __future__ import annotations

import math

import numpy as np

from cuav_env.textures import LatticeNoise
from cuav_env.worlds.base import Scene
from cuav_env.worlds.buildings import STYLES, Building, add_building, add_car, register_building
from cuav_env.worlds.meshes import MeshBuilder, Palette, add_tiles
from cuav_env.worlds.vegetation import Plant, add_plant, make_tree, top_of

PITCH = 100.0  # m between street centre lines
HALF_N = 5  # blocks -5..5 in each direction
ROAD = 9.0  # asphalt width
WALK = 3.0  # pavement width
PARK = 1  # blocks with |i|, |j| <= PARK form the park
TILE = 50.0  # m, culling tile
DOWNTOWN = (330.0, 240.0)
Z_ROAD, Z_WALK, Z_PATH, Z_WATER, Z_PLAZA = 0.08, 0.18, 0.06, 0.05, 0.12
ASPHALT, PAVEMENT, LOT, PATH, WATER, PLAZA, LINE = ((0.24, 0.24, 0.25), (0.62, 0.61, 0.58), (0.55, 0.54, 0.52),
                                                  (0.66, 0.60, 0.48), (0.20, 0.31, 0.36), (0.70, 0.68, 0.63),
                                                  (0.85, 0.82, 0.70))


SKYLINE = ((0.55, 0.58, 0.62), (0.42, 0.47, 0.54), (0.66, 0.64, 0.60), (0.35, 0.40, 0.47))


def _ring(e: float) -> tuple[tuple[float, float, float, float], ...]:
    """The four pavement rectangles (x0, y0, x1, y1) along the inside of the square |x|, |y| <= e."""
    return ((-e, -e, e, -e + WALK), (-e, e - WALK, e, e), (-e, -e + WALK, -e + WALK, e - WALK),
            (e - WALK, -e + WALK, e, e - WALK))


class Bins:
    """One mesh builder per culling tile (``kind`` documents what is added; all share a body)."""

    def __init__(self) -> None:
        self.builders: dict[tuple[str, int, int], MeshBuilder] = {}

    def __call__(self, kind: str, x: float, y: float, size: float = TILE) -> MeshBuilder:
        key = ("tile" if size == TILE else f"tile{size:g}", math.floor(x / size), math.floor(y / size))
        mb = self.builders.setdefault(key, MeshBuilder())
        mb.tag = kind
        return mb

    def all(self) -> list[MeshBuilder]:
        return [mb for _, mb in sorted(self.builders.items())]


def _lines() -> np.ndarray:
    return (np.arange(-HALF_N - 1, HALF_N + 1) + 0.5) * PITCH  # street centre lines


def _in_park(i: int, j: int) -> bool:
    return abs(i) <= PARK and abs(j) <= PARK


def _streets(bins: Bins, pal: Palette) -> list[tuple]:
    """Asphalt between intersections and intersection squares; returns kerb lines for cars."""
    lines = _lines()
    h = ROAD / 2
    kerbs = []
    for a in lines:
        for b0, b1 in zip(lines[:-1], lines[1:], strict=True):
            mid = 0.5 * (b0 + b1)
            for vertical in (True, False):
                x0, x1, y0, y1 = (a - h, a + h, b0 + h, b1 - h) if vertical else (b0 + h, b1 - h, a - h, a + h)
                cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
                inner = abs(a) < PITCH * (PARK + 0.5) and abs(mid) < PITCH * (PARK + 0.5)
                if inner:
                    continue
                mb = bins("ground", cx, cy)
                mb.add_flat(np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]]), Z_ROAD, pal.uv(ASPHALT))
                if vertical:
                    mb.add_strip((a, y0), (a, y1), 0.25, Z_ROAD + 0.01, pal.uv(LINE))
                    kerbs += [(a + k * (h - 1.1), y0 + 6, a + k * (h - 1.1), y1 - 6) for k in (-1, 1)]
                else:
                    mb.add_strip((x0, a), (x1, a), 0.25, Z_ROAD + 0.01, pal.uv(LINE))
                    kerbs += [(x0 + 6, a + k * (h - 1.1), x1 - 6, a + k * (h - 1.1)) for k in (-1, 1)]
        for b in lines:
            if abs(a) < PITCH * (PARK + 0.5) and abs(b) < PITCH * (PARK + 0.5):
                continue
            bins("ground", a, b).add_flat(np.array([[a - h, b - h], [a + h, b - h], [a + h, b + h], [a - h, b + h]]),
                                          Z_ROAD, pal.uv(ASPHALT))
    return kerbs


def _cars(bins: Bins, pal: Palette, rng: np.random.Generator, scene: Scene, kerbs: list[tuple]) -> None:
    for x0, y0, x1, y1 in kerbs:
        if rng.random() < 0.75:  # cars along a quarter of the kerbs
            continue
        length = math.hypot(x1 - x0, y1 - y0)
        yaw = math.atan2(y1 - y0, x1 - x0)
        t = rng.uniform(0.0, 6.0)
        while t < length:
            if rng.random() < 0.6:
                x, y = x0 + (x1 - x0) * t / length, y0 + (y1 - y0) * t / length
                half, top = add_car(bins("cars", x, y), pal, x, y, Z_ROAD, yaw, rng)
                scene.obstacles.add_box(x, y, half, 1.0, yaw, top)
            t += rng.uniform(6.5, 11.0)


def _block_buildings(i: int, j: int, rng: np.random.Generator) -> list[Building]:
    """Buildings of block (i, j), whose lot spans the block minus the streets."""
    cx, cy = i * PITCH, j * PITCH
    lot = PITCH - ROAD - 2 * WALK - 4.0  # buildable side
    dist = math.dist((cx, cy), DOWNTOWN)
    tall = math.exp(-0.5 * (dist / 230.0) ** 2)
    style_names = list(STYLES)
    style = style_names[int(rng.integers(0, len(style_names)))]
    kind = rng.random()
    out = []
    if kind < 0.2 + 0.3 * tall:  # a tower on a podium
        floors = int(12 + 28 * tall * rng.uniform(0.5, 1.0))
        side = rng.uniform(24.0, 34.0)
        out.append(Building(cx, cy, side, side * rng.uniform(0.8, 1.2), 0.0, floors,
                            "glass" if rng.random() < 0.5 else "dark_glass"))
        for sx in (-1, 1):
            out.append(Building(cx + sx * (lot / 2 - 9), cy, 16.0, lot * 0.9, 0.0, int(rng.integers(2, 5)), style))
    elif kind < 0.45:  # one big low building
        out.append(Building(cx, cy, lot * rng.uniform(0.75, 0.95), lot * rng.uniform(0.75, 0.95), 0.0,
                            int(rng.integers(2, 6 + int(8 * tall))), style))
    else:  # a row of 2..3 x 2 buildings
        nx = int(rng.integers(2, 4))
        w = lot / nx
        for a in range(nx):
            for b in range(2):
                floors = int(rng.integers(3, 7 + int(16 * tall)))
                s2 = style if rng.random() < 0.6 else style_names[int(rng.integers(0, len(style_names)))]
                out.append(Building(cx - lot / 2 + (a + 0.5) * w, cy + (b - 0.5) * lot / 2, w - rng.uniform(2, 5),
                                    lot / 2 - rng.uniform(2, 6), 0.0, floors, s2))
    return out


def _blocks(bins: Bins, pal: Palette, rng: np.random.Generator, scene: Scene, plants: list[Plant],
            solid: MeshBuilder) -> None:
    for i in range(-HALF_N, HALF_N + 1):
        for j in range(-HALF_N, HALF_N + 1):
            if _in_park(i, j):
                continue
            cx, cy = i * PITCH, j * PITCH
            e = PITCH / 2 - ROAD / 2
            mb = bins("ground", cx, cy)
            pocket = rng.random() < 0.12
            if pocket:  # a pocket park: pavement ring, lawn, trees
                for x0, y0, x1, y1 in _ring(e):
                    mb.add_flat(np.array([[cx + x0, cy + y0], [cx + x1, cy + y0], [cx + x1, cy + y1],
                                          [cx + x0, cy + y1]]), Z_WALK, pal.uv(PAVEMENT))
                for _ in range(int(rng.integers(8, 20))):
                    x, y = cx + rng.uniform(-e + 8, e - 8), cy + rng.uniform(-e + 8, e - 8)
                    plants.append(make_tree(rng, x, y, 0.0, 0.25, autumn_prob=0.05))
                continue
            mb.add_flat(np.array([[cx - e, cy - e], [cx + e, cy - e], [cx + e, cy + e], [cx - e, cy + e]]), Z_WALK,
                        pal.uv(LOT))
            for b in _block_buildings(i, j, rng):
                top = add_building(bins("buildings", b.x, b.y), pal, b, rng)
                register_building(scene.obstacles, b, top)
                solid.add_box((b.x, b.y, b.height / 2), (b.width, b.depth, b.height), b.yaw, uv=(0.0, 0.0), bottom=True)
            if rng.random() < 0.5:  # street trees along the pavement
                side = int(rng.integers(0, 4))
                for t in np.arange(-e + 8, e - 8, rng.uniform(10.0, 14.0)):
                    u, v = [(t, -e + 1.5), (t, e - 1.5), (-e + 1.5, t), (e - 1.5, t)][side]
                    plants.append(make_tree(rng, cx + u, cy + v, Z_WALK, 0.0, scale=0.7))


def _park(bins: Bins, pal: Palette, rng: np.random.Generator, scene: Scene, plants: list[Plant]) -> None:
    e = PITCH * (PARK + 0.5) - ROAD / 2  # park edge (inside the surrounding streets)
    for x0, y0, x1, y1 in _ring(e):
        bins("ground", 0.5 * (x0 + x1), 0.5 * (y0 + y1), 4 * TILE).add_flat(
            np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]]), Z_WALK, pal.uv(PAVEMENT))
    path_uv = pal.uv(PATH)
    r = e - 14.0
    ring = [(r * math.cos(a), r * math.sin(a) * 0.92) for a in np.linspace(0, 2 * math.pi, 41)]
    paths = [ring]
    for a in (0.25, 0.75, 1.25, 1.75):
        c, s = math.cos(a * math.pi), math.sin(a * math.pi)
        paths.append([(c * (e - 2), s * (e - 2)), (c * 60, s * 60 + 8 * c), (c * 18, s * 18)])
    pond = np.array([-70.0, 55.0]) + rng.uniform(-10, 10, 2)
    paths.append([(pond[0] + 40 * math.cos(a), pond[1] + 28 * math.sin(a)) for a in np.linspace(0, 2 * math.pi, 25)])
    segments = []
    for line in paths:
        for a, b in zip(line[:-1], line[1:], strict=True):
            mid = (0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]))
            bins("ground", *mid).add_strip(a, b, 4.0, Z_PATH, path_uv)
            segments.append((a, b))
    plaza = [(18 * math.cos(a), 18 * math.sin(a)) for a in np.linspace(0, 2 * math.pi, 25)[:-1]]
    bins("ground", 0, 0).add_flat(np.array(plaza), Z_PLAZA, pal.uv(PLAZA), centre=(0.0, 0.0))
    fountain = bins("park", 0, 0)
    fountain.add_prism((0.0, 0.0, 0.0), 5.0, 0.7, 16, pal.uv((0.78, 0.76, 0.72)))
    fountain.add_flat(np.array([(4.6 * math.cos(a), 4.6 * math.sin(a)) for a in np.linspace(0, 2 * math.pi, 17)[:-1]]),
                      0.6, pal.uv(WATER), centre=(0.0, 0.0))
    fountain.add_prism((0.0, 0.0, 0.0), 0.6, 2.4, 8, pal.uv((0.78, 0.76, 0.72)), top_radius=0.3)
    scene.obstacles.add_disc(0.0, 0.0, 5.0, 2.4)
    wobble = LatticeNoise(rng, 0.6)
    ang = np.linspace(0, 2 * math.pi, 33)[:-1]
    rad = 1.0 + 0.25 * (wobble(np.cos(ang) * 2, np.sin(ang) * 2) - 0.5)
    outline = np.stack([pond[0] + 34 * rad * np.cos(ang), pond[1] + 22 * rad * np.sin(ang)], 1)
    bins("ground", *pond).add_flat(outline, Z_WATER, pal.uv(WATER), centre=tuple(pond))
    for a in ang[::3]:
        x, y = pond[0] + 35.5 * math.cos(a), pond[1] + 23 * math.sin(a)
        rr = float(rng.uniform(0.5, 1.2))
        plants.append(Plant("rock", x, y, -0.2 * rr, rr, rr, int(rng.integers(0, 8))))
    pavilion = Building(75.0, -80.0, 12.0, 8.0, 0.4, 1, "plaster", floor_height=4.0)
    top = add_building(bins("buildings", pavilion.x, pavilion.y), pal, pavilion, rng)
    register_building(scene.obstacles, pavilion, top)
    density = LatticeNoise(rng, 70.0)
    n_trees = 0
    for _ in range(4000):
        x, y = rng.uniform(-e + 6, e - 6, 2)
        if density(x, y) < 0.45 or math.hypot(x, y) < 24 or math.hypot(x - pavilion.x, y - pavilion.y) < 12:
            continue
        if ((x - pond[0]) / 40) ** 2 + ((y - pond[1]) / 28) ** 2 < 1.15 or math.hypot(x, y) < 40 and abs(y) < 6:
            continue
        if any(_seg_dist(x, y, a, b) < 5.0 for a, b in segments):
            continue
        plants.append(make_tree(rng, float(x), float(y), 0.0, 0.2, scale=1.1, autumn_prob=0.08))
        n_trees += 1
        if n_trees >= 450:
            break


def _seg_dist(x: float, y: float, a: tuple, b: tuple) -> float:
    dx, dy = b[0] - a[0], b[1] - a[1]
    t = max(0.0, min(1.0, ((x - a[0]) * dx + (y - a[1]) * dy) / (dx * dx + dy * dy + 1e-12)))
    return math.hypot(x - a[0] - t * dx, y - a[1] - t * dy)


def _skyline(bins: Bins, pal: Palette, rng: np.random.Generator, scene: Scene, solid: MeshBuilder) -> None:
    """Clusters of towers 0.8-1.6 km out: plain boxes (their floors are sub-pixel that far)."""
    for k in range(6):
        a = 2 * math.pi * k / 6 + rng.uniform(-0.3, 0.3)
        d = rng.uniform(800.0, 1500.0)
        cx, cy = d * math.cos(a), d * math.sin(a)
        for _ in range(int(rng.integers(6, 14))):
            x, y = cx + rng.uniform(-150, 150), cy + rng.uniform(-150, 150)
            w, dd, h = rng.uniform(20, 45), rng.uniform(20, 45), rng.uniform(25, 140)
            color = SKYLINE[int(rng.integers(len(SKYLINE)))]
            bins("buildings", x, y, 4 * TILE).add_box((x, y, h / 2), (w, dd, h), 0.0, uv=pal.uv(color))
            solid.add_box((x, y, h / 2), (w, dd, h), 0.0, uv=(0.0, 0.0), bottom=True)
            scene.obstacles.add_box(x, y, w / 2, dd / 2, 0.0, h)


def build_citypark(client: int, seed: int) -> Scene:
    """Build the city park world into ``client`` (the flat ground plane is the World's)."""
    from cuav_env.sensors.ground import GroundConfig

    rng = np.random.default_rng([seed, 4])
    scene = Scene("citypark", client, seed, sun_azimuth_deg=250.0, sun_elevation_deg=45.0, flat_ground=True,
                  ground_config=GroundConfig(base_rgb=(0.29, 0.46, 0.18), dry_rgb=(0.44, 0.47, 0.25),
                                             dark_rgb=(0.17, 0.32, 0.12), patch_m=30.0, seed=21 + seed))
    pal = Palette()
    bins = Bins()
    plants: list[Plant] = []
    kerbs = _streets(bins, pal)
    _cars(bins, pal, rng, scene, kerbs)
    solid = MeshBuilder()  # collision boxes of all buildings: one triangle mesh
    _blocks(bins, pal, rng, scene, plants, solid)
    _park(bins, pal, rng, scene, plants)
    _skyline(bins, pal, rng, scene, solid)
    v, _, _, f = solid.arrays()
    scene.add_mesh_collider(v, f)
    for pl in plants:
        add_plant(bins("rocks" if pl.kind == "rock" else "vegetation", pl.x, pl.y), pal, pl, rng)
        scene.obstacles.add_disc(pl.x, pl.y, max(pl.radius, 0.3), top_of(pl))
    tex = pal.texture(client)
    add_tiles(scene, bins.all(), tex, "city")
    scene.finalize()
    return scene
