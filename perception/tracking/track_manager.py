"""Multi-target track management: association, M-of-N confirmation, deletion, track ids.

One call of :meth:`TrackManager.step` is one *scan* of one sensor (a camera frame's
detections, or one radar scan), possibly late (time stamps older than earlier scans are fine:
each filter re-orders them, see :mod:`perception.tracking.kalman`).

Per scan:

1. **Association**, two stages with ``scipy.optimize.linear_sum_assignment`` on the
   Mahalanobis cost d² (pairs failing a filter's gate or physical checks are forbidden):
   first the confirmed tracks, then the tentative ones with the measurements left over, so a
   young track started by clutter cannot take a confirmed track's measurement.
2. **Update** of each assigned track (its hit), a miss for every other track whose predicted
   position is inside the sensor's coverage (``in_coverage``; all tracks when not given).
3. **Confirmation**: a tentative track with ``confirm_m`` hits among its last ``confirm_n``
   in-coverage scans becomes confirmed; a tentative track that can no longer reach that is
   deleted.
4. **Deletion** of a confirmed track after ``delete_misses`` consecutive in-coverage misses,
   of any track not updated for ``max_coast_s`` or whose position σ exceeds
   ``max_position_std``.
5. **Initiation**: each measurement left over (from a source in ``initiate_from``) starts a
   tentative track, unless it lies inside the gate of a confirmed track (a duplicate return).
"""

from __future__ import annotations

import itertools
import math
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from perception.tracking.imm import make_filter
from perception.tracking.kalman_config import KalmanConfig
from perception.tracking.measurements import SOURCES, PositionMeasurement
from perception.validation import Config, ConfigError, is_finite_number, option

RECENT_TRUTH_UPDATES = 30
"""Measurements :attr:`Track.recent_truth_id` looks back over (one second of camera frames)."""

_FORBIDDEN = 1e12
INITIATING = ("camera", "radar")
"""The sources that start tracks by default: the ground camera only adds to tracks the others began."""


@dataclass(frozen=True)
class TrackManagerConfig(Config):
    """Track management settings; ``kalman`` configures each track's filter."""

    kalman: KalmanConfig = option(default_factory=KalmanConfig, doc="per-track filter settings")
    confirm_m: int = option(5, ge=1, doc="hits needed among the last confirm_n scans to confirm")
    confirm_n: int = option(7, ge=1, doc="window of in-coverage scans for confirmation")
    delete_misses: int = option(10, ge=1, doc="consecutive in-coverage misses that delete a confirmed track")
    max_coast_s: float = option(2.0, gt=0, doc="a track not updated for this long (s) is deleted")
    max_position_std: float = option(
        50.0, gt=0, doc="a track whose position σ (m, any axis) exceeds this is deleted"
    )
    initiate_from: tuple[str, ...] = option(INITIATING, doc="sources whose measurements may start tracks (not the "
                                                            "ground camera by default: its frames count no "
                                                            "misses, so a track it began alone would never end)")

    PRESETS = {
        "default": {},
        "fast_confirm": {"confirm_m": 2, "confirm_n": 3},
        "camera_only_init": {"initiate_from": ["camera"]},
    }

    def validate(self) -> None:
        if self.confirm_m > self.confirm_n:
            raise ConfigError(
                "confirm_m", f"{self.confirm_m!r} is not allowed; expected <= confirm_n ({self.confirm_n})"
            )
        for i, s in enumerate(self.initiate_from):
            if s not in SOURCES:
                raise ConfigError(f"initiate_from[{i}]", f"{s!r} is not allowed; choose from {list(SOURCES)}")


class Track:
    """A tracked target: its filter, status ('tentative' | 'confirmed') and bookkeeping."""

    def __init__(self, track_id: int, first: PositionMeasurement, config: TrackManagerConfig):
        self.id = track_id
        self.kf = make_filter(config.kalman, first)
        self.status = "tentative"
        self.hits: deque[bool] = deque([True], maxlen=config.confirm_n)
        self.consecutive_misses = 0
        self.last_miss_t = -math.inf
        """The scan time of the latest miss counted (a teammate's hit older than it does not undo it)."""
        self.created_t = first.t
        self.updates_by_source = {s: 0 for s in SOURCES}
        self.updates_by_source[first.source] += 1
        self.last_update_source = first.source
        """The source of the measurement at :attr:`last_update_t` (the latest in time)."""
        self.truth_ids: dict[int, int] = {}
        self._recent_truth_ids: deque[int] = deque(maxlen=RECENT_TRUTH_UPDATES)
        self._note_truth(first)

    def _note_truth(self, m: PositionMeasurement) -> None:
        if m.truth_id is not None:
            self.truth_ids[m.truth_id] = self.truth_ids.get(m.truth_id, 0) + 1
            self._recent_truth_ids.append(m.truth_id)

    @property
    def confirmed(self) -> bool:
        """Whether the track has passed M-of-N confirmation."""
        return self.status == "confirmed"

    @property
    def t(self) -> float:
        """Time of the filter's state (the latest accepted measurement)."""
        return self.kf.t

    @property
    def position(self) -> np.ndarray:
        """Position estimate (3,) at :attr:`t`."""
        return self.kf.position

    @property
    def velocity(self) -> np.ndarray:
        """Velocity estimate (3,) at :attr:`t`."""
        return self.kf.velocity

    @property
    def covariance(self) -> np.ndarray:
        """State covariance (6, 6) at :attr:`t`."""
        return self.kf.P.copy()

    @property
    def n_updates(self) -> int:
        """Number of measurements fused into the track."""
        return self.kf.n_updates

    @property
    def last_update_t(self) -> float:
        """Stamp of the latest accepted measurement."""
        return self.kf.last_update_t

    @property
    def majority_truth_id(self) -> int | None:
        """Simulation scoring only: the truth id that gave most of the track's measurements."""
        return max(self.truth_ids, key=self.truth_ids.__getitem__) if self.truth_ids else None

    @property
    def recent_truth_id(self) -> int | None:
        """Simulation scoring only: the truth id that gave most of the last ``RECENT_TRUTH_UPDATES``
        measurements (a track that swapped onto another target says so within that many updates)."""
        if not self._recent_truth_ids:
            return None
        counts: dict[int, int] = {}
        for k in self._recent_truth_ids:
            counts[k] = counts.get(k, 0) + 1
        return max(counts, key=lambda k: (counts[k], k == self._recent_truth_ids[-1]))

    def state_at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(x, P) predicted to ``t`` (the current state when t is not after :attr:`t`)."""
        return self.kf.predicted(t)

    def __repr__(self) -> str:
        pos = np.round(self.position, 2).tolist()
        return f"Track(id={self.id}, {self.status}, n={self.n_updates}, pos={pos})"


class TrackManager:
    """Tracks several targets from scans of position measurements (camera and radar)."""

    def __init__(self, config: TrackManagerConfig | None = None):
        self.config = config or TrackManagerConfig()
        self._gate = self.config.kalman.gate_threshold
        self.tracks: list[Track] = []
        self._ids = itertools.count(1)
        self.accepted_by_source: dict[str, int] = dict.fromkeys(SOURCES, 0)
        """Measurements every track took, by source, since the last reset (a late one that a filter rejected
        as ``too_old``, or any that gated out, is not counted)."""

    def reset(self) -> None:
        """Forget all tracks; ids restart at 1."""
        self.tracks = []
        self._ids = itertools.count(1)
        self.accepted_by_source = dict.fromkeys(SOURCES, 0)

    def confirmed_tracks(self) -> list[Track]:
        """The confirmed tracks, oldest first."""
        return [tr for tr in self.tracks if tr.confirmed]

    def best_track(self) -> Track | None:
        """The confirmed track with the most updates (the single-target estimate), or None."""
        conf = self.confirmed_tracks()
        return max(conf, key=lambda tr: (tr.n_updates, -tr.id)) if conf else None

    def _assign(
        self, group: list[Track], ms: Sequence[PositionMeasurement], free: list[int]
    ) -> list[tuple[Track, int]]:
        if not group or not free:
            return []
        if len(group) == 1 and len(free) == 1:  # the common single-target case needs no solver
            return [(group[0], free[0])] if group[0].kf.assess(ms[free[0]])[0] == "accepted" else []
        cost = np.full((len(group), len(free)), _FORBIDDEN)
        for i, tr in enumerate(group):
            for j, mi in enumerate(free):
                reason, d2 = tr.kf.assess(ms[mi])
                if reason == "accepted":
                    cost[i, j] = d2
        rows, cols = linear_sum_assignment(cost)
        return [(group[r], free[c]) for r, c in zip(rows, cols, strict=True) if cost[r, c] < _FORBIDDEN]

    def step(
        self,
        t: float,
        measurements: Sequence[PositionMeasurement],
        in_coverage: Callable[[np.ndarray], bool] | None = None,
    ) -> list[Track]:
        """Process one scan of one sensor at time ``t`` (s); returns the confirmed tracks.

        ``t`` is the time the scan is processed (used for coasting/deletion); measurements keep
        their own stamps. ``in_coverage(position) -> bool`` says whether the sensor could have
        seen a track at its predicted position; only such tracks count a miss.
        """
        cfg = self.config
        if not is_finite_number(t):
            raise ValueError(f"t: {t!r} is not allowed; expected a finite scan time in seconds")
        if measurements is None:
            raise ValueError("measurements: None is not allowed; pass [] for a scan without measurements")
        ms = list(measurements)
        for i, m in enumerate(ms):
            if not isinstance(m, PositionMeasurement):
                raise ValueError(
                    f"measurements[{i}]: {type(m).__name__} is not allowed; expected PositionMeasurement"
                )
        free = list(range(len(ms)))
        pairs: list[tuple[Track, int]] = []
        for group in (
            [tr for tr in self.tracks if tr.confirmed],
            [tr for tr in self.tracks if not tr.confirmed],
        ):
            got = self._assign(group, ms, free)
            pairs += got
            taken = {mi for _, mi in got}
            free = [mi for mi in free if mi not in taken]
        hit_tracks: set[int] = set()
        for tr, mi in sorted(pairs, key=lambda p: ms[p[1]].t):
            res = tr.kf.process(ms[mi])
            if res.accepted:
                # a teammate's frame that arrived late is evidence from before the misses counted since
                if ms[mi].source != "teammate" or ms[mi].t >= tr.last_miss_t:
                    hit_tracks.add(tr.id)
                tr.updates_by_source[ms[mi].source] += 1
                self.accepted_by_source[ms[mi].source] += 1
                if ms[mi].t >= tr.last_update_t:
                    tr.last_update_source = ms[mi].source
                tr._note_truth(ms[mi])
            else:  # cannot happen for an in-order scan; a late one may be re-judged after re-ordering
                free.append(mi)
        survivors = []
        for tr in self.tracks:
            x, P = tr.state_at(t)
            if tr.id in hit_tracks:
                tr.hits.append(True)
                tr.consecutive_misses = 0
            elif in_coverage is None or in_coverage(x[:3]):
                tr.hits.append(False)
                tr.consecutive_misses += 1
                tr.last_miss_t = t
            if not tr.confirmed and sum(tr.hits) >= cfg.confirm_m:
                tr.status = "confirmed"
            if self._keep(tr, t, P):
                survivors.append(tr)
        self.tracks = survivors
        self._initiate(ms, sorted(free), t)
        return self.confirmed_tracks()

    def _keep(self, tr: Track, t: float, P: np.ndarray) -> bool:
        cfg = self.config
        if not tr.confirmed and len(tr.hits) - sum(tr.hits) > cfg.confirm_n - cfg.confirm_m:
            return False
        if tr.confirmed and tr.consecutive_misses >= cfg.delete_misses:
            return False
        if t - tr.last_update_t > cfg.max_coast_s:
            return False
        return math.sqrt(max(P[0, 0], P[1, 1], P[2, 2])) <= cfg.max_position_std

    def _initiate(self, ms: Sequence[PositionMeasurement], free: list[int], t: float) -> None:
        confirmed = self.confirmed_tracks()
        for mi in free:
            m = ms[mi]
            if m.source not in self.config.initiate_from:
                continue
            if any(tr.kf.assess(m)[1] <= self._gate for tr in confirmed):
                continue
            self.tracks.append(Track(next(self._ids), m, self.config))
