"""Footprints of everything that stands on the ground (trees, rocks, buildings, blocks).

Used for :meth:`Scene.clearance` (spawns, crash checks): the top of the highest obstacle
whose footprint contains a point. Footprints are discs (trees, rocks) or rotated
rectangles (buildings, blocks), indexed in a uniform grid so a query looks at a handful.
"""

from __future__ import annotations

import math
from collections import defaultdict

CELL = 32.0  # m, grid cell of the index


class ObstacleMap:
    """Discs and rotated rectangles with a top height; point queries in O(1)."""

    def __init__(self) -> None:
        self._shapes: list[tuple] = []
        self._grid: dict[tuple[int, int], list[int]] = defaultdict(list)

    def __len__(self) -> int:
        return len(self._shapes)

    def _index(self, k: int, x0: float, y0: float, x1: float, y1: float) -> None:
        for i in range(math.floor(x0 / CELL), math.floor(x1 / CELL) + 1):
            for j in range(math.floor(y0 / CELL), math.floor(y1 / CELL) + 1):
                self._grid[(i, j)].append(k)

    def add_disc(self, x: float, y: float, radius: float, top: float) -> None:
        """A round footprint (tree crown, rock) reaching up to ``top`` (m, world z)."""
        if not radius > 0:
            raise ValueError(f"obstacle radius: {radius!r} is not allowed; need > 0")
        k = len(self._shapes)
        self._shapes.append(("disc", x, y, radius * radius, top))
        self._index(k, x - radius, y - radius, x + radius, y + radius)

    def add_box(self, x: float, y: float, half_x: float, half_y: float, yaw: float, top: float) -> None:
        """A rectangle centred at (x, y), half sizes along its own axes, turned by ``yaw``."""
        if not (half_x > 0 and half_y > 0):
            raise ValueError(f"obstacle half sizes: {(half_x, half_y)!r} are not allowed; need > 0")
        k = len(self._shapes)
        c, s = math.cos(yaw), math.sin(yaw)
        self._shapes.append(("box", x, y, c, s, half_x, half_y, top))
        ex = abs(c) * half_x + abs(s) * half_y
        ey = abs(s) * half_x + abs(c) * half_y
        self._index(k, x - ex, y - ey, x + ex, y + ey)

    def top(self, x: float, y: float) -> float:
        """Highest top (m) of the footprints containing (x, y); ``-inf`` when none does."""
        best = -math.inf
        for k in self._grid.get((math.floor(x / CELL), math.floor(y / CELL)), ()):
            shape = self._shapes[k]
            if shape[0] == "disc":
                _, sx, sy, r2, top = shape
                if (x - sx) ** 2 + (y - sy) ** 2 <= r2 and top > best:
                    best = top
            else:
                _, sx, sy, c, s, hx, hy, top = shape
                dx, dy = x - sx, y - sy
                if abs(c * dx + s * dy) <= hx and abs(-s * dx + c * dy) <= hy and top > best:
                    best = top
        return best
