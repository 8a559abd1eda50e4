"""The "landscape" world: meadows, wooded hills, a lake with a rocky shore, a dirt track,
and mountains on the horizon.

Two height grids share one height function: a fine one (6 m) over the inner 1152 m square
where drones fly, and a coarse one (48 m) for the mountain ring out to 2.1 km. The function
is 0 along the square where they meet, so the two join without cracks. Inside, the area
around the origin is kept gentle (spawns), hills rise from ~150 m out, and a lake lies
about 230 m from the origin.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from cuav_env.textures import FractalNoise, LatticeNoise, tileable_detail
from cuav_env.worlds.base import Scene
from cuav_env.worlds.meshes import MeshBuilder
from cuav_env.worlds.terrain import ColourMap, Decorate, HeightGrid, TileAtlas, add_collision, add_ground_tiles
from cuav_env.worlds.vegetation import PLANT_COLOURS, Plant, add_plant, make_tree, register, scatter

INNER = 576.0  # m, half size of the fine grid
SPACING = 8.0
TILE_CELLS = 8  # 64 m tiles
OUTER = 2304.0
OUTER_SPACING = 48.0
OUTER_TILE_CELLS = 12  # 576 m tiles
WATER = (0.19, 0.31, 0.38)
DETAIL_RES = 0.375  # m per texel of the tileable detail pattern
SEAM_BAND = 70.0  # m over which the terrain returns to 0 at the fine grid's edge


def smoothstep(e0: float, e1: float, x: np.ndarray) -> np.ndarray:
    t = np.clip((np.asarray(x, dtype=float) - e0) / (e1 - e0), 0.0, 1.0)
    return t * t * (3 - 2 * t)


class LandscapeTerrain:
    """The random shape of one landscape (all from ``rng``) and its exact height query."""

    def __init__(self, rng: np.random.Generator):
        self.n_base = FractalNoise(rng, 320.0, 4)
        self.n_small = LatticeNoise(rng, 45.0)
        self.n_ridge = FractalNoise(rng, 700.0, 4, gain=0.55)
        self.n_big = LatticeNoise(rng, 1400.0)
        self.n_shore = LatticeNoise(rng, 30.0)
        hills = []
        ang = rng.uniform(0, 2 * math.pi)
        self.lake_centre = np.array([math.cos(ang), math.sin(ang)]) * rng.uniform(200.0, 250.0)
        while len(hills) < 11:
            r, a = rng.uniform(190.0, 500.0), rng.uniform(0, 2 * math.pi)
            x, y = r * math.cos(a), r * math.sin(a)
            if math.dist((x, y), self.lake_centre) < 210.0:
                continue
            hills.append((x, y, rng.uniform(12.0, 48.0), rng.uniform(45.0, 110.0), rng.uniform(45.0, 110.0),
                          rng.uniform(0, math.pi)))
        self.hills = np.array(hills)
        self.lake_axes = (rng.uniform(70.0, 95.0), rng.uniform(45.0, 62.0))
        self.lake_angle = rng.uniform(0, math.pi)
        self.lake_depth = 5.0
        self.water_level = 0.0
        self.water_level = float(np.round(self._inner(*self.lake_centre, lake=False) - 0.5, 3))
        n = int(round(2 * INNER / SPACING))
        t = -INNER + SPACING * np.arange(n + 1)
        X, Y = np.meshgrid(t, t)
        self.fine = HeightGrid(-INNER, -INNER, SPACING, self.raw(X, Y))
        m = int(round(2 * OUTER / OUTER_SPACING))
        t = -OUTER + OUTER_SPACING * np.arange(m + 1)
        X, Y = np.meshgrid(t, t)
        self.coarse = HeightGrid(-OUTER, -OUTER, OUTER_SPACING, self.raw(X, Y))
        a, b = self.lake_axes
        reach = 1.25 * max(a, b)
        cx, cy = self.lake_centre
        self.water_rect = (cx - reach, cy - reach, cx + reach, cy + reach)

    # --- shape ---------------------------------------------------------------------------
    def lake_distance(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Normalised distance from the lake centre: < ~1 is water."""
        c, s = math.cos(self.lake_angle), math.sin(self.lake_angle)
        dx, dy = x - self.lake_centre[0], y - self.lake_centre[1]
        a, b = self.lake_axes
        d = np.hypot((c * dx + s * dy) / a, (-s * dx + c * dy) / b)
        return d / (1.0 + 0.3 * (self.n_shore(x, y) - 0.5))

    def _inner(self, x: np.ndarray, y: np.ndarray, lake: bool = True) -> np.ndarray:
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        rr = np.hypot(x, y)
        base = 14.0 * (self.n_base(x, y) - 0.5) + 2.5 * (self.n_small(x, y) - 0.5)
        hills = np.zeros_like(x)
        for hx, hy, amp, sx, sy, rot in self.hills:
            c, s = math.cos(rot), math.sin(rot)
            u, v = c * (x - hx) + s * (y - hy), -s * (x - hx) + c * (y - hy)
            hills += amp * np.exp(-0.5 * ((u / sx) ** 2 + (v / sy) ** 2))
        w = smoothstep(50.0, 170.0, rr)
        h = base * (0.2 + 0.8 * w) + hills * w
        if lake:
            wl = self.water_level
            d = self.lake_distance(x, y)
            wp = smoothstep(1.9, 1.15, d)
            h = h * (1 - wp) + (wl + 0.8) * wp
            h = np.where((d > 0.98) & (d < 2.3), np.maximum(h, wl + 0.3), h)
            basin = wl + 0.8 - (self.lake_depth + 0.8) * np.clip(1.0 - d * d, 0.0, 1.0) ** 0.6
            h = np.where(d < 1.0, np.minimum(h, basin), h)
        return h

    def raw(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """The height function before triangulation (both grids sample it)."""
        cheb = np.maximum(np.abs(x), np.abs(y))
        seam = smoothstep(0.0, SEAM_BAND, np.abs(cheb - INNER))
        ridge = self.n_ridge(x, y)
        ridged = (1.0 - np.abs(2.0 * ridge - 1.0)) ** 1.6
        amp = (0.3 + 0.9 * self.n_big(x, y)) * (25.0 + 300.0 * smoothstep(INNER, 1900.0, cheb))
        inner = self._inner(np.where(cheb <= INNER, x, 0.0), np.where(cheb <= INNER, y, 0.0))
        return np.where(cheb <= INNER, inner, amp * ridged) * seam

    # --- exact queries -------------------------------------------------------------------
    def terrain_height(self, x: float, y: float) -> float:
        """The drawn terrain surface (without water)."""
        if abs(x) <= INNER and abs(y) <= INNER:
            return self.fine.height(x, y)
        if abs(x) <= OUTER and abs(y) <= OUTER:
            return self.coarse.height(x, y)
        return 0.0

    def height(self, x: float, y: float) -> float:
        """Ground or water surface, whichever is higher (what is drawn and what collides)."""
        h = self.terrain_height(x, y)
        x0, y0, x1, y1 = self.water_rect
        if x0 <= x <= x1 and y0 <= y <= y1 and h < self.water_level:
            return self.water_level
        return h


def _track(rng: np.random.Generator, lake: np.ndarray) -> np.ndarray:
    """A winding dirt track from the south edge past the origin to the lake shore (polyline)."""
    pts = [np.array([rng.uniform(-200, 200), -INNER + 20])]
    goal = lake * 0.72
    for k in range(1, 25):
        t = k / 24
        target = (1 - t) * pts[0] + t * goal if t < 1 else goal
        wobble = np.array([math.sin(7 * t + rng.uniform(0, 0.4)), math.cos(5 * t)]) * 25.0 * (1 - t)
        pts.append(target + wobble)
    return np.array(pts)


def _distance_to_polyline(x: np.ndarray, y: np.ndarray, pts: np.ndarray) -> np.ndarray:
    best = np.full(x.shape, np.inf)
    for (ax, ay), (bx, by) in zip(pts[:-1], pts[1:], strict=True):
        dx, dy = bx - ax, by - ay
        t = np.clip(((x - ax) * dx + (y - ay) * dy) / (dx * dx + dy * dy), 0.0, 1.0)
        best = np.minimum(best, np.hypot(x - ax - t * dx, y - ay - t * dy))
    return best


def _colour_fn(terrain: LandscapeTerrain, forest: FractalNoise, rng: np.random.Generator,
               track: np.ndarray) -> Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray], np.ndarray]:
    """Ground colour (N, 3) at points (x, y, z) with surface normal z-component ``nz``."""
    n_dry, n_patch, n_fine = LatticeNoise(rng, 160.0), LatticeNoise(rng, 30.0), LatticeNoise(rng, 4.0)

    def colour(x: np.ndarray, y: np.ndarray, h: np.ndarray, nz: np.ndarray) -> np.ndarray:
        slope = np.sqrt(np.maximum(1.0 / np.maximum(nz, 1e-3) ** 2 - 1.0, 0.0))
        lush, dry = np.array([0.27, 0.43, 0.16]), np.array([0.50, 0.50, 0.29])
        c = lush + (dry - lush) * (0.8 * smoothstep(0.55, 0.85, n_dry(x, y)))[:, None]
        c = c * (0.86 + 0.28 * n_patch(x, y))[:, None]
        f = smoothstep(0.5, 0.6, forest(x, y))[:, None]
        c = c * (1 - f) + np.array([0.19, 0.27, 0.12]) * f
        wood = (smoothstep(25.0, 60.0, h) * smoothstep(170.0, 120.0, h) * smoothstep(0.4, 0.6, n_dry(-y, x)))[:, None]
        c = c * (1 - wood) + np.array([0.15, 0.23, 0.12]) * wood
        rock = np.clip(smoothstep(0.55, 1.1, slope) + smoothstep(150.0, 230.0, h), 0, 1)[:, None]
        c = c * (1 - rock) + np.array([0.47, 0.45, 0.42]) * rock
        snow = (smoothstep(230.0, 290.0, h) * smoothstep(1.4, 0.7, slope))[:, None]
        c = c * (1 - snow) + np.array([0.90, 0.91, 0.94]) * snow
        wl = terrain.water_level
        sand = (smoothstep(1.0, 0.3, h - wl) * (terrain.lake_distance(x, y) < 1.8))[:, None]
        c = c * (1 - sand) + np.array([0.58, 0.54, 0.41]) * sand
        path = smoothstep(4.5, 2.0, _distance_to_polyline(x, y, track))[:, None]
        c = c * (1 - path) + np.array([0.53, 0.46, 0.34]) * path
        cheb = np.maximum(np.abs(x), np.abs(y))
        haze = 0.5 * smoothstep(500.0, 2100.0, cheb)[:, None]
        c = c * (1 - haze) + np.array([0.60, 0.66, 0.72]) * haze
        return np.clip(c * (0.95 + 0.1 * n_fine(x, y))[:, None], 0.0, 1.0)

    return colour


def _plants(terrain: LandscapeTerrain, forest: FractalNoise, rng: np.random.Generator) -> list[Plant]:
    grid = terrain.fine
    slope_grid = HeightGrid(grid.x0, grid.y0, grid.spacing, grid.slope())
    conifer_noise = LatticeNoise(rng, 250.0)

    def tree_density(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        rr = np.hypot(x, y)
        f = smoothstep(0.5, 0.6, forest(x, y))
        dens = 0.45 * f * smoothstep(90.0, 160.0, rr) + 0.02 + 0.06 * f
        dens = dens * (terrain.lake_distance(x, y) > 1.25) * (slope_grid.heights(x, y) < 0.8)
        return dens * (rr > 45.0) * (np.maximum(np.abs(x), np.abs(y)) < INNER - 12.0)

    def rock_density(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        d = terrain.lake_distance(x, y)
        shore = ((d > 0.95) & (d < 1.35)) * 0.25
        steep = smoothstep(0.35, 0.7, slope_grid.heights(x, y)) * 0.3
        return (shore + steep + 0.004) * (np.hypot(x, y) > 30.0) * (np.maximum(np.abs(x), np.abs(y)) < INNER - 8)

    plants: list[Plant] = []
    pts = scatter(rng, -INNER, -INNER, INNER, INNER, 8.0, tree_density)
    zs = grid.heights(pts[:, 0], pts[:, 1])
    conifer = np.minimum(0.15 + 0.7 * smoothstep(0.45, 0.7, conifer_noise(pts[:, 0], pts[:, 1])) + 0.2 * (zs > 25.0),
                         0.95)
    for (x, y), z, c in zip(pts.tolist(), zs.tolist(), conifer.tolist(), strict=True):
        plants.append(make_tree(rng, x, y, z, c, autumn_prob=0.05))
    for x, y in scatter(rng, -INNER, -INNER, INNER, INNER, 9.0, rock_density).tolist():
        r = float(rng.uniform(0.4, 2.2) ** 1.3)
        plants.append(Plant("rock", x, y, grid.height(x, y) - 0.2 * r, r * rng.uniform(0.6, 1.1), r,
                            int(rng.integers(0, 8))))
    bush = scatter(rng, -INNER, -INNER, INNER, INNER, 14.0, lambda x, y: 0.5 * tree_density(x, y) + 0.05)
    for x, y in bush.tolist():
        if terrain.lake_distance(np.array(x), np.array(y)) > 1.1:
            h = float(rng.uniform(0.8, 2.2))
            plants.append(Plant("bush", x, y, grid.height(x, y) - 0.1, h, h * rng.uniform(0.7, 1.3),
                                int(rng.integers(0, 12))))
    return plants


def _decorator(terrain: LandscapeTerrain, plants: list[Plant], rng: np.random.Generator) -> Decorate:
    """Adds each tile's trees, bushes and rocks, and its part of the lake surface."""
    size = TILE_CELLS * SPACING
    bins: dict[tuple[int, int], list[Plant]] = {}
    for pl in plants:
        bins.setdefault((math.floor((pl.x + INNER) / size), math.floor((pl.y + INNER) / size)), []).append(pl)
    wx0, wy0, wx1, wy1 = terrain.water_rect
    z = terrain.water_level

    def decorate(ti: int, tj: int, mb: MeshBuilder, atlas: TileAtlas) -> None:
        for pl in bins.get((ti, tj), ()):
            mb.tag = "rocks" if pl.kind == "rock" else "vegetation"
            add_plant(mb, atlas, pl, rng)
        mb.tag = "water"
        x0, y0 = max(wx0, -INNER + ti * size), max(wy0, -INNER + tj * size)
        x1, y1 = min(wx1, -INNER + (ti + 1) * size), min(wy1, -INNER + (tj + 1) * size)
        if x1 > x0 and y1 > y0:
            mb.add_flat(np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]]), z, atlas.uv(WATER))

    return decorate


def build_landscape(client: int, seed: int) -> Scene:
    """Build the landscape world into ``client``."""
    terrain = LandscapeTerrain(np.random.default_rng([seed, 1]))
    rng = np.random.default_rng([seed, 2])
    scene = Scene("landscape", client, seed, height_fn=terrain.height, terrain=terrain, sun_azimuth_deg=225.0,
                  sun_elevation_deg=36.0)
    forest = FractalNoise(rng, 260.0, 3)
    colour = _colour_fn(terrain, forest, rng, _track(rng, terrain.lake_centre))
    detail = tileable_detail(256, rng)
    plants = _plants(terrain, forest, rng)
    register(scene.obstacles, plants)
    palette = (*PLANT_COLOURS, WATER)
    add_ground_tiles(scene, terrain.fine, TILE_CELLS, ColourMap(colour, terrain.fine, INNER, 2.0), detail,
                     DETAIL_RES, lambda x, y: 128 if max(abs(x), abs(y)) < 300.0 else 64, palette=palette,
                     decorate=_decorator(terrain, plants, rng))
    n_outer = int(round(2 * OUTER / (OUTER_SPACING * OUTER_TILE_CELLS)))
    hole = int(round((OUTER - INNER) / (OUTER_SPACING * OUTER_TILE_CELLS)))

    def outer_tile(i: int, j: int) -> bool:
        return not (hole <= i < n_outer - hole and hole <= j < n_outer - hole)

    add_ground_tiles(scene, terrain.coarse, OUTER_TILE_CELLS, ColourMap(colour, terrain.coarse, OUTER, 12.0),
                     detail, 8 * DETAIL_RES, lambda x, y: 64, keep=outer_tile)
    add_collision(scene, terrain.fine)
    cells_hole = hole * OUTER_TILE_CELLS
    n_cells = terrain.coarse.ni
    add_collision(scene, terrain.coarse, lambda i, j: (i < cells_hole) | (i >= n_cells - cells_hole)
                  | (j < cells_hole) | (j >= n_cells - cells_hole))
    wx0, wy0, wx1, wy1 = terrain.water_rect
    wz = terrain.water_level
    scene.add_mesh_collider(np.array([[wx0, wy0, wz], [wx1, wy0, wz], [wx1, wy1, wz], [wx0, wy1, wz]]),
                            np.array([[0, 1, 2], [0, 2, 3]]))
    scene.finalize()
    return scene
