"""Procedural worlds: ``"flat"``, ``"blocks"``, ``"landscape"``, ``"citypark"``.

``build_scene(name, client, seed)`` builds one into a PyBullet client and returns its
:class:`~cuav_env.worlds.base.Scene` (tiles for frustum culling, exact ground height,
obstacle clearance, default sun). Everything is generated here from the seed.
"""

from __future__ import annotations

from cuav_env.worlds.base import Frustum, Scene, Tile

WORLDS = ("flat", "blocks", "landscape", "citypark")


def build_scene(name: str, client: int, seed: int = 0) -> Scene:
    """Build world ``name`` (one of :data:`WORLDS`) into ``client``, deterministically from ``seed``."""
    if name not in WORLDS:
        raise ValueError(f"world: {name!r} is not allowed; choose one of {list(WORLDS)}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"world seed: {seed!r} is not allowed; need an integer >= 0")
    if name == "flat":  # the original world: only the World's flat ground plane
        scene = Scene("flat", client, seed, flat_ground=True)
        scene.finalize()
        return scene
    if name == "blocks":
        from cuav_env.worlds.blocks import build_blocks

        return build_blocks(client, seed)
    if name == "landscape":
        from cuav_env.worlds.landscape import build_landscape

        return build_landscape(client, seed)
    from cuav_env.worlds.citypark import build_citypark

    return build_citypark(client, seed)


__all__ = ["WORLDS", "Frustum", "Scene", "Tile", "build_scene"]
