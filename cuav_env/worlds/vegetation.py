"""Low-poly trees, bushes and rocks, scattered deterministically and merged per tile.

Triangle budget per object (TinyRenderer pays for every triangle of a drawn tile):
broadleaf tree 26, conifer 24, bush 20, rock 20.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from cuav_env.worlds.meshes import MeshBuilder, Palette
from cuav_env.worlds.obstacles import ObstacleMap

if TYPE_CHECKING:
    from cuav_env.worlds.terrain import TileAtlas

BROADLEAF_GREENS = ((0.20, 0.33, 0.11), (0.24, 0.38, 0.13), (0.17, 0.29, 0.10), (0.28, 0.40, 0.15),
                    (0.22, 0.35, 0.16), (0.31, 0.42, 0.14))
AUTUMN = ((0.55, 0.42, 0.12), (0.50, 0.28, 0.10))
CONIFER_GREENS = ((0.11, 0.21, 0.11), (0.13, 0.24, 0.13), (0.09, 0.18, 0.10), (0.15, 0.26, 0.12))
BARK = ((0.30, 0.22, 0.15), (0.26, 0.20, 0.15), (0.36, 0.30, 0.24))
ROCK = ((0.46, 0.45, 0.42), (0.40, 0.39, 0.37), (0.52, 0.50, 0.46), (0.43, 0.40, 0.35))
PLANT_COLOURS = (*BROADLEAF_GREENS, *AUTUMN, *CONIFER_GREENS, *BARK, *ROCK)  # every colour add_plant uses


@dataclass(frozen=True)
class Plant:
    """One object to place: ``kind`` in {"broadleaf", "conifer", "bush", "rock"}."""

    kind: str
    x: float
    y: float
    z: float  # ground height at the foot
    height: float
    radius: float
    shade: int  # index into the colour tables
    autumn: bool = False


def scatter(rng: np.random.Generator, x0: float, y0: float, x1: float, y1: float, spacing: float,
            density: Callable[[np.ndarray, np.ndarray], np.ndarray]) -> np.ndarray:
    """Points (N, 2): one jittered candidate per ``spacing`` cell, kept with probability
    ``density(x, y)`` in [0, 1] (a stratified, blue-noise-like pattern)."""
    xs = np.arange(x0, x1, spacing)
    ys = np.arange(y0, y1, spacing)
    X, Y = np.meshgrid(xs, ys)
    X = X.ravel() + rng.uniform(0.1, 0.9, X.size) * spacing
    Y = Y.ravel() + rng.uniform(0.1, 0.9, Y.size) * spacing
    keep = rng.random(X.size) < np.clip(density(X, Y), 0.0, 1.0)
    return np.stack([X[keep], Y[keep]], 1)


def add_plant(mb: MeshBuilder, pal: Palette | TileAtlas, plant: Plant, rng: np.random.Generator) -> None:
    """Append one object's triangles to ``mb``."""
    x, y, z, h, r = plant.x, plant.y, plant.z, plant.height, plant.radius
    if plant.kind == "broadleaf":
        greens = AUTUMN if plant.autumn else BROADLEAF_GREENS
        leaf = pal.uv(greens[plant.shade % len(greens)])
        bark = pal.uv(BARK[plant.shade % len(BARK)])
        mb.add_prism((x, y, z - 0.3), 0.06 * h, 0.55 * h, 3, bark, top_radius=0.035 * h, phase=rng.uniform(0, 2))
        mb.add_blob((x, y, z + 0.62 * h), (r, r * rng.uniform(0.85, 1.0), 0.42 * h), leaf, rng)
    elif plant.kind == "conifer":
        needle = pal.uv(CONIFER_GREENS[plant.shade % len(CONIFER_GREENS)])
        bark = pal.uv(BARK[plant.shade % len(BARK)])
        ph = rng.uniform(0, 2 * math.pi)
        mb.add_prism((x, y, z - 0.3), 0.035 * h, 0.3 * h, 3, bark, top_radius=0.03 * h, phase=ph)
        mb.add_cone((x, y, z + 0.18 * h), r, 0.55 * h, 6, needle, phase=ph)
        mb.add_cone((x, y, z + 0.48 * h), 0.68 * r, 0.52 * h, 6, needle, phase=ph + 0.5, cap=False)
    elif plant.kind == "bush":
        leaf = pal.uv(BROADLEAF_GREENS[plant.shade % len(BROADLEAF_GREENS)])
        mb.add_blob((x, y, z + 0.35 * h), (r, r, 0.6 * h), leaf, rng, roughness=0.2)
    elif plant.kind == "rock":
        stone = pal.uv(ROCK[plant.shade % len(ROCK)])
        mb.add_blob((x, y, z + 0.15 * h), (r, r * rng.uniform(0.6, 1.0), 0.65 * h), stone, rng,
                    roughness=0.3, flat=True)
    else:
        raise ValueError(f"plant.kind: {plant.kind!r} is not allowed; choose one of "
                         "['broadleaf', 'conifer', 'bush', 'rock']")


def top_of(plant: Plant) -> float:
    """World z of the object's highest point."""
    if plant.kind == "broadleaf":
        return plant.z + 1.04 * plant.height
    if plant.kind == "conifer":
        return plant.z + plant.height
    if plant.kind == "bush":
        return plant.z + 0.95 * plant.height
    return plant.z + 0.8 * plant.height


def register(obstacles: ObstacleMap, plants: list[Plant]) -> None:
    """Add every object's footprint to ``obstacles``."""
    for pl in plants:
        obstacles.add_disc(pl.x, pl.y, max(pl.radius, 0.3), top_of(pl))


def make_tree(rng: np.random.Generator, x: float, y: float, z: float, conifer_prob: float,
              scale: float = 1.0, autumn_prob: float = 0.0) -> Plant:
    """A tree of random species, size and shade."""
    if rng.random() < conifer_prob:
        h = scale * rng.uniform(9.0, 20.0)
        return Plant("conifer", x, y, z, h, h * rng.uniform(0.2, 0.26), int(rng.integers(0, 12)))
    h = scale * rng.uniform(7.0, 16.0)
    return Plant("broadleaf", x, y, z, h, h * rng.uniform(0.3, 0.42), int(rng.integers(0, 12)),
                 autumn=bool(rng.random() < autumn_prob))
