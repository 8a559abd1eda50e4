"""Observers sharing what their cameras measure (``TeamConfig.share_detections``): a datalink between pipelines.

After every observer's pipeline has taken its step, each one's camera measurements of its latest frame (every
detection it converted, false alarms included, in the world frame with the covariance its pipeline gave them:
its own position and attitude errors booked in) go to every other live observer's pipeline as source
``'teammate'`` (:meth:`Perception.update_teammate`), relabelled with the receiver's truth ids. They arrive one
control step after the receiver's own estimate of that step, so they shape its next one: an ideal link with one
step of latency, no loss. What is sent is measurements, not tracks, so no estimate is counted twice.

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

from collections.abc import Sequence

from cuav_env.drones.drone import Drone
from cuav_env.envs.team_ground import truth_ids
from cuav_env.sensing import SensorEstimator
from perception.tracking import PositionMeasurement


def relay_camera_measurements(estimators: Sequence[SensorEstimator], drones_of: Sequence[Sequence[Drone]],
                              live: Sequence[int]) -> int:
    """Send each live observer's camera measurements of this step's frame to every other live observer
    (``drones_of[i]``: observer ``i``'s target then its other intruders, its truth ids' order). Returns how many
    measurements were delivered."""
    delivered = 0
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
            ms = [PositionMeasurement(m.t, m.z, m.R_total, "teammate",
                                      mine[drone_of[m.truth_id]] if m.truth_id in drone_of else m.truth_id, m.origin)
                  for m in sent]
            estimators[i].perception.update_teammate(inputs.frame.t, ms)
            delivered += len(ms)
    return delivered
