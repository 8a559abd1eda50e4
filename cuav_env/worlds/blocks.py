"""The "blocks" world: a flat field with a few large blocks; mostly sky behind a target."""

from __future__ import annotations

import math

import numpy as np

from cuav_env.worlds.base import Scene, Tile
from cuav_env.worlds.meshes import MeshBuilder, Palette

TINTS = ((0.80, 0.79, 0.76), (0.62, 0.62, 0.64), (0.78, 0.70, 0.60), (0.64, 0.40, 0.34), (0.50, 0.58, 0.68),
         (0.40, 0.41, 0.43))
N_BLOCKS = 10


def _place(rng: np.random.Generator) -> list[tuple[float, float, float, float, float, float]]:
    """(x, y, width, depth, height, yaw) of non-overlapping blocks, none near the origin."""
    blocks: list[tuple[float, float, float, float, float, float]] = []
    while len(blocks) < N_BLOCKS:
        r, a = rng.uniform(50.0, 320.0), rng.uniform(0, 2 * math.pi)
        w, d = rng.uniform(12.0, 45.0), rng.uniform(12.0, 45.0)
        h = rng.uniform(8.0, 24.0) if rng.random() < 0.6 else rng.uniform(24.0, 50.0)
        x, y = r * math.cos(a), r * math.sin(a)
        if all(math.dist((x, y), (bx, by)) > 0.75 * (math.hypot(w, d) + math.hypot(bw, bd)) + 10.0
               for bx, by, bw, bd, _, _ in blocks):
            blocks.append((x, y, w, d, h, rng.uniform(0, math.pi / 2)))
    return blocks


def build_blocks(client: int, seed: int) -> Scene:
    """Build the blocks world into ``client`` (the flat ground plane is the World's)."""
    from cuav_env.sensors.ground import GroundConfig

    rng = np.random.default_rng([seed, 3])
    scene = Scene("blocks", client, seed, sun_azimuth_deg=140.0, sun_elevation_deg=52.0, flat_ground=True,
                  ground_config=GroundConfig(base_rgb=(0.36, 0.47, 0.22), dry_rgb=(0.58, 0.55, 0.36),
                                             dark_rgb=(0.22, 0.33, 0.14), patch_m=45.0, seed=11 + seed))
    pal = Palette(cells=4)
    builders = []
    solid = MeshBuilder()  # every block's collision box, one triangle mesh
    for k, (x, y, w, d, h, yaw) in enumerate(_place(rng)):
        parts = [((x, y, h / 2), (w, d, h))]
        if k % 3 == 0:  # a smaller block on top of every third one
            parts.append(((x, y, 1.2 * h), (0.55 * w, 0.55 * d, 0.4 * h)))
        uv = pal.uv(TINTS[int(rng.integers(0, len(TINTS)))])
        mb = MeshBuilder()
        for centre, size in parts:
            mb.add_box(centre, size, yaw, uv=uv)
            solid.add_box(centre, size, yaw, uv=(0.0, 0.0), bottom=True)
            scene.obstacles.add_box(centre[0], centre[1], size[0] / 2, size[1] / 2, yaw, centre[2] + size[2] / 2)
        builders.append(mb)
    v, _, _, f = solid.arrays()
    scene.add_mesh_collider(v, f)
    tex = pal.texture(client)
    for mb in builders:
        body, lo, hi, tris = mb.create_body(client, tex)
        scene.tiles.append(Tile(body, lo, hi, tris, "blocks"))
    scene.finalize()
    return scene
