"""One ground radar read by several observers' pipelines (:class:`~cuav_env.envs.team.TeamPursuitEnv`).

Each observer's estimator numbers the drones its own way (its target is 1, the others 2, 3, ...), so it
asks a radar for a scan of its own list. With one radar in the airspace, the scan at a time stamp must be
one draw: the first reader to ask at that time draws it from the radar; every other reader gets the same
detections (same noise, same misses, same false alarms), each relabelled with that reader's truth id of
the drone it came from (matched by the drone's exact position, which every reader takes from the same
step's truth).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from cuav_env.sensors.radar import Radar, RadarDetection, Target


class SharedRadar:
    """A :class:`Radar` whose scans several readers (:meth:`reader`) share."""

    def __init__(self, radar: Radar):
        self.radar = radar
        self._scan: tuple[float, list[Target], list[RadarDetection]] | None = None

    def reader(self) -> RadarReader:
        """A view of this radar with its own scan schedule, for one estimator."""
        return RadarReader(self)

    def new_episode(self, rng: np.random.Generator) -> None:
        """A new episode: the radar draws from ``rng`` (whichever reader asks first) and forgets its last scan
        (time stamps start again at 0)."""
        self.radar.reset(rng)
        self._scan = None

    def scan_at(self, t: float, targets: Sequence[Target]) -> list[RadarDetection]:
        """The scan at ``t``: drawn now if none was at ``t``, else the one drawn, relabelled for ``targets``."""
        if self._scan is None or self._scan[0] != t:
            self._scan = (t, list(targets), self.radar.scan(t, targets))
            return list(self._scan[2])
        _, drawn_for, detections = self._scan
        position_of = {int(tid): np.asarray(pos, dtype=float) for tid, pos, _ in drawn_for}
        out = []
        for d in detections:
            if d.truth_id < 0:  # a false alarm
                out.append(d)
                continue
            where = position_of[d.truth_id]
            ids = [int(tid) for tid, pos, _ in targets if np.array_equal(np.asarray(pos, dtype=float), where)]
            if len(ids) != 1:
                raise ValueError(f"targets: {len(ids)} drones at {where.tolist()} in this reader's list; every "
                                 "reader of a shared radar lists the same drones at the same step")
            out.append(dataclasses.replace(d, truth_id=ids[0]))
        return out


class RadarReader:
    """What one estimator reads as its radar: the shared radar's config, coverage and scans, on a schedule of
    its own (every reader is due at every scan time)."""

    def __init__(self, shared: SharedRadar):
        self.shared = shared
        self.config = shared.radar.config
        self._next_scan = 0

    def reset(self, rng: np.random.Generator | None = None) -> None:
        """A new episode for this reader: its first scan is due at t = 0. ``rng`` is not used: the radar draws
        from the stream :meth:`SharedRadar.new_episode` gave it, one for every reader."""
        self._next_scan = 0

    def due(self, t: float) -> bool:
        """Whether a scan is due at ``t`` for this reader (scans at k / update_rate)."""
        return t >= self._next_scan / self.config.update_rate - 1e-9

    def scan(self, t: float, targets: Sequence[Target]) -> list[RadarDetection]:
        """The shared scan at ``t`` with this reader's truth ids; advances this reader's schedule."""
        self._next_scan = math.floor(t * self.config.update_rate + 1e-9) + 1
        return self.shared.scan_at(t, targets)

    def in_coverage(self, position_world: np.ndarray) -> bool:
        """Whether a world point is inside the radar's range limits and field of view."""
        return self.shared.radar.in_coverage(position_world)
