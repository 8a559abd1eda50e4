"""Which of the pipeline's tracks it reports as *the* target.

Without a designation the choice is the trusted track with the most updates, kept while it stays
trusted; without a trusted track, the radar cue with the most radar updates. With several intruders
about that would follow whichever one the sensors saw most, so an operator (or the command system that
sends the observer) can **designate** one: a world position at a time. From then on:

- the reported track is kept while it stays trusted;
- otherwise the candidate is the track, trusted or not yet confirmed, nearest to where the designated
  intruder is expected (the last reported state carried forward at constant velocity), inside a gate that
  grows with the time since that state (up to a cap); it is reported once it is trusted, and nothing is
  reported while the nearest one is still unconfirmed (a trusted track farther away is not taken meanwhile,
  neither as a track nor as a radar cue);
- a track that took a measurement of the same scan as the designated one while that one was being
  reported, farther than ``gate_m`` from it, is a different intruder and is never taken for it (two
  tracks updated by one scan are two objects; a second track on the designated intruder, which a tracker
  may start after a jump while the first coasts, is not updated together with it and stays eligible).

So losing the designated intruder reports nothing (the observer holds its last belief's course or
searches) rather than another intruder.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from perception.tracking import Track
from perception.validation import is_finite_number


@dataclass(frozen=True)
class _Reference:
    t: float
    position: np.ndarray
    velocity: np.ndarray


class TrackSelector:
    """Chooses the reported track (see the module docstring); ``gate_m`` + ``gate_speed_m_s`` x the age of
    the reference, at most ``gate_max_m``, is how far from the expected position a track may be to take
    over a designation."""

    def __init__(self, gate_m: float, gate_speed_m_s: float, gate_max_m: float):
        self.gate_m = float(gate_m)
        self.gate_speed_m_s = float(gate_speed_m_s)
        self.gate_max_m = float(gate_max_m)
        self.reset()

    def reset(self) -> None:
        """Forget the choice and any designation."""
        self._best_id: int | None = None
        self._reference: _Reference | None = None
        self._not_designated: set[int] = set()

    @property
    def designated(self) -> bool:
        """Whether an intruder has been designated since the last reset."""
        return self._reference is not None

    def designate(self, t: float, position: Sequence[float], velocity: Sequence[float] | None = None) -> None:
        """Follow the intruder at ``position`` (world, m) at ``t`` (s), moving at ``velocity`` (m/s; zero when
        not known) from now on."""
        pos = np.asarray(position, dtype=float)
        vel = np.zeros(3) if velocity is None else np.asarray(velocity, dtype=float)
        if not is_finite_number(t):
            raise ValueError(f"designate: t={t!r} is not allowed; expected a finite time (s)")
        for name, v in (("position", pos), ("velocity", vel)):
            if v.shape != (3,) or not np.all(np.isfinite(v)):
                raise ValueError(f"designate: {name}={v.tolist()!r} is not allowed; expected 3 finite values")
        self._reference = _Reference(float(t), pos, vel)
        self._best_id = None
        self._not_designated = set()

    def _miss(self, track: Track) -> float:
        """How far ``track`` is from the expected position, less the gate (m; <= 0 inside it)."""
        ref = self._reference
        assert ref is not None
        t = max(track.t, ref.t)
        expected = ref.position + ref.velocity * (t - ref.t)
        gate = min(self.gate_m + self.gate_speed_m_s * (t - ref.t), self.gate_max_m)
        return float(np.linalg.norm(track.state_at(t)[0][:3] - expected)) - gate

    def _nearest(self, usable: Sequence[Track], tracks: Sequence[Track]) -> Track | None:
        """The track nearest the expected position, inside the gate, among the ``usable`` ones and the not yet
        confirmed ones of ``tracks`` (a confirmed track that is not usable cannot hold the report back)."""
        ids = {tr.id for tr in usable}
        pool = [*usable, *(tr for tr in tracks if tr.id not in ids and not tr.confirmed)]
        inside = [(self._miss(tr), tr.id, tr) for tr in pool if tr.id not in self._not_designated]
        inside = [c for c in inside if c[0] <= 0.0]
        return min(inside, key=lambda c: (c[0], c[1]))[2] if inside else None

    def best(self, trusted: Sequence[Track], tracks: Sequence[Track] = ()) -> Track | None:
        """The reported track among the ``trusted`` ones (oldest first), or None; ``tracks`` are all the
        pipeline's tracks (the unconfirmed ones matter after a designation)."""
        if not trusted:
            self._best_id = None
            return None
        for tr in trusted:
            if tr.id == self._best_id:
                if self._reference is not None:
                    self._exclude_others(tr, trusted)
                return tr
        if self._reference is not None:
            trusted_ids = {tr.id for tr in trusted}
            nearest = self._nearest(trusted, tracks)
            best = nearest if nearest is not None and nearest.id in trusted_ids else None
            self._best_id = best.id if best is not None else None
            if best is not None:
                self._exclude_others(best, trusted)
            return best
        best = max(trusted, key=lambda tr: (tr.n_updates, -tr.id))
        self._best_id = best.id
        return best

    def _exclude_others(self, chosen: Track, trusted: Sequence[Track]) -> None:
        """Trusted tracks updated by the same scan as the reported one, well apart from it, are other
        intruders. A teammate's frame has the same time stamp as the observer's own but is another scan (another
        camera, its own errors), so an update from it proves nothing either way."""
        t = chosen.last_update_t
        here = chosen.state_at(t)[0][:3]
        if chosen.last_update_source == "teammate":
            return
        for o in trusted:
            if o.id != chosen.id and o.last_update_t == t and o.last_update_source != "teammate" \
                    and float(np.linalg.norm(o.state_at(t)[0][:3] - here)) > self.gate_m:
                self._not_designated.add(o.id)

    def cue(self, candidates: Sequence[Track], radar_updates: dict[int, int], tracks: Sequence[Track] = ()
            ) -> Track | None:
        """The reported radar cue among ``candidates`` (``radar_updates``: each one's radar update count);
        after a designation, the nearest eligible track of all ``tracks`` when it is a candidate."""
        if self._reference is not None:
            nearest = self._nearest(candidates, tracks)
            return nearest if nearest is not None and any(nearest is c for c in candidates) else None
        if not candidates:
            return None
        return max(candidates, key=lambda tr: (radar_updates[tr.id], -tr.id))

    def note(self, track: Track, t: float) -> None:
        """``track`` was reported at ``t``: with a designation, where it is becomes the expected position."""
        if self._reference is None or not math.isfinite(t):
            return
        x, _ = track.state_at(max(t, track.t))
        self._reference = _Reference(max(t, track.t), x[:3].copy(), x[3:6].copy())
