"""Heightfield terrain as mesh tiles, with an exact height query and matching collision.

A :class:`HeightGrid` holds heights on a regular grid; every grid square is split into the
triangles (a, b, c) and (a, c, d) with a = (i, j), b = (i+1, j), c = (i+1, j+1), d = (i, j+1).
The same triangles are drawn (one visual-only body per tile with its own texture), collide
(static concave triangle meshes, a few large chunks) and answer :meth:`HeightGrid.height`
by barycentric interpolation, so the altitude the env uses equals what a ray hits.
Heights are rounded to the millimetre once, before anything uses them.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import cv2
import numpy as np
import pybullet as p

from cuav_env.textures import write_png
from cuav_env.worlds.base import Scene, Tile
from cuav_env.worlds.meshes import MeshBuilder


class HeightGrid:
    """Heights ``z[j, i]`` at ``(x0 + i*spacing, y0 + j*spacing)``."""

    def __init__(self, x0: float, y0: float, spacing: float, z: np.ndarray):
        if not spacing > 0:
            raise ValueError(f"terrain spacing: {spacing!r} is not allowed; need > 0")
        self.x0, self.y0, self.spacing = float(x0), float(y0), float(spacing)
        self.z = np.round(np.asarray(z, dtype=float), 3)
        self.nj, self.ni = self.z.shape[0] - 1, self.z.shape[1] - 1  # cells
        self._rows = self.z.tolist()

    @property
    def x1(self) -> float:
        return self.x0 + self.ni * self.spacing

    @property
    def y1(self) -> float:
        return self.y0 + self.nj * self.spacing

    def contains(self, x: float, y: float) -> bool:
        return self.x0 <= x <= self.x1 and self.y0 <= y <= self.y1

    def height(self, x: float, y: float) -> float:
        """Height of the triangulated surface at (x, y) (clamped to the grid's edge)."""
        gx = min(max((x - self.x0) / self.spacing, 0.0), self.ni)
        gy = min(max((y - self.y0) / self.spacing, 0.0), self.nj)
        i, j = min(int(gx), self.ni - 1), min(int(gy), self.nj - 1)
        fx, fy = gx - i, gy - j
        r0, r1 = self._rows[j], self._rows[j + 1]
        za, zb, zc, zd = r0[i], r0[i + 1], r1[i + 1], r1[i]
        if fx >= fy:
            return za + (zb - za) * fx + (zc - zb) * fy
        return za + (zc - zd) * fx + (zd - za) * fy

    def heights(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Vectorised :meth:`height`."""
        gx = np.clip((np.asarray(x, dtype=float) - self.x0) / self.spacing, 0.0, self.ni)
        gy = np.clip((np.asarray(y, dtype=float) - self.y0) / self.spacing, 0.0, self.nj)
        i = np.minimum(gx.astype(np.int64), self.ni - 1)
        j = np.minimum(gy.astype(np.int64), self.nj - 1)
        fx, fy = gx - i, gy - j
        z = self.z
        za, zb, zc, zd = z[j, i], z[j, i + 1], z[j + 1, i + 1], z[j + 1, i]
        upper = za + (zb - za) * fx + (zc - zb) * fy
        lower = za + (zc - zd) * fx + (zd - za) * fy
        return np.where(fx >= fy, upper, lower)

    def normals(self) -> np.ndarray:
        """Smooth vertex normals (nj+1, ni+1, 3) from central differences."""
        dzdy, dzdx = np.gradient(self.z, self.spacing)
        n = np.stack([-dzdx, -dzdy, np.ones_like(self.z)], axis=-1)
        return n / np.linalg.norm(n, axis=-1, keepdims=True)

    def slope(self) -> np.ndarray:
        """|grad z| at the vertices."""
        dzdy, dzdx = np.gradient(self.z, self.spacing)
        return np.hypot(dzdx, dzdy)

    def patch(self, i0: int, j0: int, ni: int, nj: int) -> tuple[np.ndarray, np.ndarray]:
        """Vertices ((nj+1)*(ni+1), 3) and triangles (2*ni*nj, 3) of cells [i0, i0+ni) x [j0, j0+nj)."""
        ii, jj = np.meshgrid(np.arange(i0, i0 + ni + 1), np.arange(j0, j0 + nj + 1))
        verts = np.stack([self.x0 + ii * self.spacing, self.y0 + jj * self.spacing, self.z[jj, ii]], -1)
        a = (np.arange(nj)[:, None] * (ni + 1) + np.arange(ni)[None, :]).ravel()
        b, c, d = a + 1, a + ni + 2, a + ni + 1
        faces = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
        return verts.reshape(-1, 3), faces


ColourFn = Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray], np.ndarray]


class ColourMap:
    """Ground colours sampled on a regular grid over a square, looked up bilinearly.

    ``colour(x, y, z, normal_z)`` (vectorised, RGB in [0, 1]) is evaluated once per grid
    sample (``resolution`` m apart, heights and normals from ``grid``), not per texel.
    """

    def __init__(self, colour: ColourFn, grid: HeightGrid, half: float, resolution: float):
        n = int(round(2 * half / resolution))
        t = -half + resolution * np.arange(n + 1)
        X, Y = np.meshgrid(t, t)
        h = grid.heights(X, Y)
        gy, gx = np.gradient(h, resolution)
        nz = 1.0 / np.sqrt(1.0 + gx * gx + gy * gy)
        rgb = colour(X.ravel(), Y.ravel(), h.ravel(), nz.ravel()).reshape(n + 1, n + 1, 3)
        self.rgb = np.ascontiguousarray(rgb, dtype=np.float32)  # row j at y = -half + j * resolution
        self.x0 = self.y0 = -half
        self.res = resolution

    def sample(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        mx = ((x - self.x0) / self.res).astype(np.float32)
        my = ((y - self.y0) / self.res).astype(np.float32)
        return cv2.remap(self.rgb, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)


def tile_texture(colours: ColourMap, x0: float, y0: float, size: float, px: int, detail: np.ndarray,
                 detail_res: float, strength: float = 0.3) -> np.ndarray:
    """Texture (px, px, 3) uint8 of the square [x0, x0+size] x [y0, y0+size]: the colour map
    times a tileable detail pattern indexed in world space (``detail_res`` m per texel), so
    neighbouring tiles join seamlessly. Row 0 is the north edge (texture v = 1)."""
    t = np.arange(px) * (size / (px - 1))
    X, Y = np.meshgrid(x0 + t, y0 + size - t)
    rgb = colours.sample(X, Y)
    n = detail.shape[0]
    d = detail[np.floor(Y / detail_res).astype(np.int64) % n, np.floor(X / detail_res).astype(np.int64) % n]
    rgb = rgb * (1.0 - strength + 2.0 * strength * d[..., None])
    return np.clip(rgb * 255.0 + 0.5, 0, 255).astype(np.uint8)


RGB = tuple[float, float, float]


class TileAtlas:
    """One tile's texture layout: its ground image (``px`` x ``px``) on top and below it a
    strip of flat colour cells (``CELL`` x ``CELL`` texels) for everything else the tile
    carries (trees, rocks, water), so a tile is one body with one texture."""

    CELL = 2

    def __init__(self, px: int, colours: Sequence[RGB]):
        self.px = px
        self.per_row = px // self.CELL
        rows = max(1, math.ceil(len(colours) / self.per_row))
        self.width, self.height = px, px + rows * self.CELL
        self.colours = [tuple(int(round(255 * min(1.0, max(0.0, c)))) for c in rgb) for rgb in colours]
        self._index = {rgb: k for k, rgb in enumerate(self.colours)}

    def uv(self, rgb: RGB) -> tuple[float, float]:
        """Texture coordinate of a strip colour (one of those given at construction)."""
        key = tuple(int(round(255 * min(1.0, max(0.0, c)))) for c in rgb)
        if key not in self._index:
            raise ValueError(f"tile colour: {rgb!r} is not allowed; it is not in this world's palette")
        r, c = divmod(self._index[key], self.per_row)
        u = (c + 0.5) * self.CELL / self.width
        return u, 1.0 - (self.px + (r + 0.5) * self.CELL) / self.height

    def ground_uv(self, verts: np.ndarray, x0: float, y0: float, size: float) -> np.ndarray:
        """Texture coordinates of ground vertices: the tile's corners on its corner texels' centres."""
        px = self.px
        u = (0.5 + (verts[:, 0] - x0) / size * (px - 1)) / self.width
        v = 1.0 - (px - 0.5 - (verts[:, 1] - y0) / size * (px - 1)) / self.height
        return np.stack([u, v], 1)

    def image(self, ground: np.ndarray) -> np.ndarray:
        img = np.zeros((self.height, self.width, 3), dtype=np.uint8)
        img[:self.px] = ground
        for k, rgb in enumerate(self.colours):
            r, c = divmod(k, self.per_row)
            y, x = self.px + r * self.CELL, c * self.CELL
            img[y:y + self.CELL, x:x + self.CELL] = rgb
        return img


Decorate = Callable[[int, int, MeshBuilder, TileAtlas], None]


def add_ground_tiles(scene: Scene, grid: HeightGrid, tile_cells: int, colours: ColourMap, detail: np.ndarray,
                     detail_res: float, px_for: Callable[[float, float], int],
                     keep: Callable[[int, int], bool] | None = None, palette: Sequence[RGB] = (),
                     decorate: Decorate | None = None, kind: str = "ground") -> None:
    """One body per ``tile_cells`` x ``tile_cells`` block of grid cells: its terrain (smooth
    normals, its own ground texture of ``px_for(centre_x, centre_y)`` texels a side whose edge
    texels neighbours share: no seams) plus whatever ``decorate(ti, tj, mesh, atlas)`` adds
    in the colours of ``palette``."""
    cid = scene.client
    normals = grid.normals().reshape(-1, 3)
    size = tile_cells * grid.spacing
    for tj in range(grid.nj // tile_cells):
        for ti in range(grid.ni // tile_cells):
            if keep is not None and not keep(ti, tj):
                continue
            i0, j0 = ti * tile_cells, tj * tile_cells
            verts, faces = grid.patch(i0, j0, tile_cells, tile_cells)
            ii, jj = np.meshgrid(np.arange(i0, i0 + tile_cells + 1), np.arange(j0, j0 + tile_cells + 1))
            x0, y0 = grid.x0 + i0 * grid.spacing, grid.y0 + j0 * grid.spacing
            atlas = TileAtlas(px_for(x0 + size / 2, y0 + size / 2), palette)
            mb = MeshBuilder("terrain")
            mb.add(verts, normals[(jj * (grid.ni + 1) + ii).ravel()], atlas.ground_uv(verts, x0, y0, size), faces)
            if decorate is not None:
                decorate(ti, tj, mb, atlas)
            img = atlas.image(tile_texture(colours, x0, y0, size, atlas.px, detail, detail_res))
            tex = p.loadTexture(str(write_png(img, "terrain")), physicsClientId=cid)
            body, lo, hi, tris = mb.create_body(cid, tex)
            scene.tiles.append(Tile(body, lo, hi, tris, kind, tally=tuple(sorted(mb.tally.items()))))


def add_collision(scene: Scene, grid: HeightGrid, keep_cell: Callable[[np.ndarray, np.ndarray], np.ndarray] | None
                  = None) -> None:
    """One static triangle-mesh collision body for the grid's cells (``keep_cell(i, j)``,
    vectorised over cell indices, may leave some out, e.g. where a finer grid lies)."""
    verts, faces = grid.patch(0, 0, grid.ni, grid.nj)
    if keep_cell is not None:
        jj, ii = np.divmod(np.arange(grid.ni * grid.nj), grid.ni)
        mask = np.asarray(keep_cell(ii, jj), dtype=bool)
        faces = faces[np.concatenate([mask, mask])]
    scene.add_mesh_collider(verts, faces)
