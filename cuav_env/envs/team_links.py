"""Observers sharing what their cameras measure (``TeamConfig.share_detections``): a datalink between pipelines.

After every observer's pipeline has taken its step, each one's camera measurements of its latest frame (every
detection it converted, false alarms included, in the world frame with the covariance its pipeline gave them: its
own position and attitude errors booked in) go to every other live observer's pipeline as source ``'teammate'``
(:meth:`Perception.update_teammate`), relabelled with the receiver's truth ids. One frame from one sender to one
receiver is one message, carried by a :class:`Datalink` (``TeamConfig.datalink``): by default an ideal link, where
it arrives one control step after the receiver's own estimate of that step, so it shapes its next one; a degraded
link loses messages (independently, or in fades: ``burst_length_steps``), drops those between observers too far
apart, and delivers the rest ``latency_steps`` steps after their frame. Each filter fuses a late measurement at
its own time stamp and re-processes what came after it; one older than the filter's history
(``KalmanConfig.history_length``, 64 measurements of that track: about 2 s of the receiver's own frames, less with
radar and other teammates) is rejected as ``too_old``, so a long latency fuses less
(``LinkCounts.measurements_fused`` says how much), and a late hit does not undo the misses the receiver's own
camera counted after its frame. What is sent is measurements, not tracks, so no estimate is counted twice.

What the receiving filter does not model: each sender's measurements carry that observer's per-episode
errors (its yaw and GNSS biases, the range error of a drone type's assumed width), which its pipeline books
in ``R`` as if they were fresh noise on every frame, as the receiver's own camera's are; each teammate adds
another such stream, so a track's covariance across the senders' lines of sight can be optimistic (in S3 it
was not measurably: NEES median 3.15 with sharing, 3.18 without; README, "Is the covariance honest?"). With
``range_calibration`` on (off by default) a sender's range scale is learnt from its own track, which the
receiver's and the radar's data also fed. A teammate's measurement is a hit like any other for confirmation
and for the misses count (it can confirm a track the receiver's own sensors began and keep it alive while
the receiver's camera misses it); it starts no track and counts no miss.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from cuav_env.drones.drone import Drone
from cuav_env.envs.team_ground import truth_ids
from cuav_env.sensing import SensorEstimator
from cuav_env.team_config import DatalinkConfig
from perception.tracking import PositionMeasurement


@dataclass(frozen=True, eq=False)
class Message:
    """One frame's camera measurements from observer ``sender`` to observer ``receiver`` (its truth ids)."""

    sender: int
    receiver: int
    t: float
    measurements: tuple[PositionMeasurement, ...]


@dataclass
class LinkCounts:
    """An episode's messages to one receiver. ``sent`` (one per frame with measurements, sender and
    receiver live) = ``lost`` + ``out_of_range`` (the two farther apart than the link's range when it was
    sent) + ``delivered`` (handed to the receiver's pipeline) + ``dropped_done`` (the receiver was done when
    it arrived) + in flight (not arrived yet: :meth:`Datalink.received_by` counts them from its queue).
    ``measurements_delivered`` counts what the delivered ones held, ``measurements_fused`` what the
    receiver's tracks took of it (not gated out, not ``too_old``)."""

    sent: int = 0
    lost: int = 0
    out_of_range: int = 0
    delivered: int = 0
    dropped_done: int = 0
    measurements_delivered: int = 0
    measurements_fused: int = 0


@dataclass
class Datalink:
    """Carries :class:`Message` objects with the latency, loss and range of ``config``; ``reset`` at each
    episode with a random stream of its own (drawn from only when messages can be lost)."""

    config: DatalinkConfig = field(default_factory=DatalinkConfig)
    counts: dict[int, LinkCounts] = field(default_factory=dict)
    """The episode's messages by receiver."""
    _queue: deque[tuple[int, Message]] = field(default_factory=deque, init=False, repr=False)
    _rng: np.random.Generator | None = field(default=None, init=False, repr=False)
    _fading: np.ndarray | None = field(default=None, init=False, repr=False)  # pairs in the bad state (fades)

    def reset(self, rng: np.random.Generator | None) -> None:
        """A new episode: nothing in flight, the counts at zero; ``rng`` draws the losses (None: a link that
        loses nothing)."""
        if rng is None and self.config.loss_probability > 0:
            raise ValueError("rng: None is not allowed for a link that loses messages")
        self._queue.clear()
        self.counts = {}
        self._rng = rng
        self._fading = None

    def received_by(self, receiver: int) -> dict[str, int]:
        """The episode's messages to observer ``receiver`` so far (:class:`LinkCounts` as a dict, with
        ``in_flight``: those still queued)."""
        in_flight = sum(1 for _, m in self._queue if m.receiver == receiver)
        return {**dataclasses.asdict(self.counts.get(receiver, LinkCounts())), "in_flight": in_flight}

    def send(self, step: int, messages: Sequence[Message], positions: Sequence[np.ndarray] | None) -> None:
        """Queue this step's ``messages`` (``positions[i]``: observer ``i``'s position now, one per observer;
        needed for a link with a range or losses). Call it at every step, with or without messages: a lossy
        link draws one number per (sender, receiver) pair of observers at each step whatever is sent, so one
        pair's traffic never shifts another's losses (paired comparisons keep their common random numbers)."""
        cfg = self.config
        lossy = cfg.loss_probability > 0.0
        if positions is None and (cfg.max_range_m is not None or lossy):
            raise ValueError("positions: None is not allowed for a link with a range or losses")
        lost = None
        if lossy:
            assert self._rng is not None and positions is not None  # reset refuses a lossy link without a stream
            lost = self._losses(self._rng.random((len(positions), len(positions))))
        for m in messages:
            counts = self.counts.setdefault(m.receiver, LinkCounts())
            counts.sent += 1
            if cfg.max_range_m is not None and math.dist(positions[m.sender], positions[m.receiver]) > cfg.max_range_m:
                counts.out_of_range += 1
                continue
            if lost is not None and lost[m.sender, m.receiver]:
                counts.lost += 1
                continue
            # due latency_steps - 1 steps after this one: this step's frames are stamped one step back (the
            # pipelines read the sensors interpolated to the previous step), so latency 1 is the next estimate
            self._queue.append((step + cfg.latency_steps - 1, m))

    def _losses(self, draws: np.ndarray) -> np.ndarray:
        """Which pairs lose what they send this step, from one uniform draw per pair. Independent losses: a draw
        below the loss probability p. Fades: each pair's chain steps on its draw, lost below p + (1 − p)·λ after a
        loss and below p·(1 − λ) after a delivery (:meth:`DatalinkConfig.fade_correlation`; the first step starts it
        in its stationary distribution, below p); with the shortest burst length λ = 0 and both thresholds are p
        exactly, so both give the same losses from the same draws."""
        p = self.config.loss_probability
        lam = self.config.fade_correlation()
        if lam is None or self._fading is None:
            lost = draws < p
        else:
            lost = np.where(self._fading, draws < p + (1.0 - p) * lam, draws < p * (1.0 - lam))
        if lam is not None:
            self._fading = lost
        return lost

    def deliver(self, step: int, estimators: Sequence[SensorEstimator], live: Sequence[int]) -> int:
        """Fuse every message due by ``step`` into its receiver's pipeline (dropped when the receiver is done);
        returns the measurements delivered."""
        delivered = 0
        alive = set(live)
        while self._queue and self._queue[0][0] <= step:
            _, m = self._queue.popleft()
            counts = self.counts[m.receiver]
            if m.receiver not in alive:
                counts.dropped_done += 1
                continue
            perception = estimators[m.receiver].perception
            before = perception.tracks.accepted_by_source["teammate"]
            perception.update_teammate(m.t, list(m.measurements))
            counts.delivered += 1
            counts.measurements_delivered += len(m.measurements)
            counts.measurements_fused += perception.tracks.accepted_by_source["teammate"] - before
            delivered += len(m.measurements)
        return delivered


def relay_camera_measurements(estimators: Sequence[SensorEstimator], drones_of: Sequence[Sequence[Drone]],
                              live: Sequence[int], link: Datalink | None = None, step: int = 0,
                              positions: Sequence[np.ndarray] | None = None) -> int:
    """Send each live observer's camera measurements of this step's frame to every other live observer
    (``drones_of[i]``: observer ``i``'s target then its other intruders, its truth ids' order) over ``link``
    (None: the ideal one; ``positions`` the observers' positions, needed for a link with a range), and deliver
    what is due. Returns how many measurements were delivered."""
    link = link if link is not None else Datalink()
    link.send(step, camera_messages(estimators, drones_of, live), positions)
    return link.deliver(step, estimators, live)


def camera_messages(estimators: Sequence[SensorEstimator], drones_of: Sequence[Sequence[Drone]],
                    live: Sequence[int]) -> list[Message]:
    """This step's messages: each live observer's camera measurements of its latest frame, one message to
    each other live observer, relabelled with the receiver's truth ids."""
    messages: list[Message] = []
    ids = [truth_ids(drones) for drones in drones_of]
    for j in live:
        inputs = estimators[j].last_inputs
        if inputs is None or inputs.frame is None or inputs.result is None or not inputs.result.observations:
            continue
        drone_of = {tid: d for d, tid in ids[j].items()}
        sent = [o.measurement for o in inputs.result.observations]
        sender = estimators[j].perception
        if sender.config.own_position_error == "radar":  # its R leaves its own position error out: book it in
            own = sender.own_state(inputs.frame.t)
            if own is not None:
                sent = [PositionMeasurement(m.t, m.z, m.R + own[2], m.source, m.truth_id, m.origin, m.correlated)
                        for m in sent]
        for i in live:
            if i == j:
                continue
            mine = ids[i]
            # the sender's correlated range error is its own score, not the receiver's: booked as white (R_total)
            ms = tuple(PositionMeasurement(m.t, m.z, m.R_total, "teammate",
                                           mine[drone_of[m.truth_id]] if m.truth_id in drone_of else m.truth_id,
                                           m.origin) for m in sent)
            messages.append(Message(j, i, inputs.frame.t, ms))
    return messages
