"""Python lists for pybullet's mesh calls, shared by every world built in one process.

pybullet 3.2.7's ``createVisualShape`` / ``createCollisionShape`` keep two references to each list
passed as ``vertices`` / ``indices`` / ``uvs`` / ``normals``, and to each inner per-vertex list, after
copying the data into the engine (their reference counts rise by 2 per call and nothing lowers them),
so every world built kept its meshes' lists alive: tens of MB more for each ``landscape`` or
``citypark`` env made in a process. A world is built from a fixed seed, so each env of a kind builds
the same meshes again: handing pybullet the very same list objects keeps one copy per distinct mesh
instead of one per env (``tests/test_worlds.py``).
"""

from __future__ import annotations

import hashlib
from typing import Any

import numpy as np

_LISTS: dict[tuple[str, tuple[int, ...], bytes], list[Any]] = {}


def mesh_list(values: np.ndarray) -> list[Any]:
    """``values.tolist()``, the same list object for the same contents (never modify it)."""
    a = np.ascontiguousarray(values)
    key = (a.dtype.str, a.shape, hashlib.blake2b(a.tobytes(), digest_size=16).digest())
    found = _LISTS.get(key)
    if found is None:
        found = _LISTS[key] = a.tolist()
    return found
