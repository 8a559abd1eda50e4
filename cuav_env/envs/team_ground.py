"""One ground pan-tilt camera read by every observer of a team (SPEC §6: "one radar, one PTZ camera").

A frame is one draw, as a real camera gives one image: the truth of every target and intruder through it
is found once, the detector model and the encoders draw once (from the camera's own stream, labelled as
the first observer numbers the drones, so a team of one draws as :class:`PursuitEnv` does), and each
observer's pipeline gets those same detections relabelled with its own truth ids (its target
``TARGET_ID``, its other intruders ``other_target_id(k)`` in its own order). The head follows one pair's
belief (``TeamConfig.ground_camera_follows``), never the truth.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Container, Mapping, Sequence

from cuav_env.drones.drone import Drone, DroneState
from cuav_env.estimation import TARGET_ID, other_target_id
from cuav_env.sensor_inputs import GroundCameraInput
from cuav_env.sensors.camera import ImageEffects
from cuav_env.sensors.ground_camera import GroundCamera, GroundFrame
from cuav_env.truth import compute_truth


def truth_ids(drones: Sequence[Drone]) -> dict[Drone, int]:
    """One observer's truth id of each drone: its target (first) ``TARGET_ID``, the others ``other_target_id(k)``."""
    return {d: TARGET_ID if k == 0 else other_target_id(k - 1) for k, d in enumerate(drones)}


def shared_ground_frames(camera: GroundCamera, draw: Callable[[GroundFrame], GroundCameraInput], t: float,
                         effects: ImageEffects, drones_of: Sequence[Sequence[Drone]],
                         states: Mapping[Drone, DroneState], viewer: DroneState,
                         hide: Container[int] | None) -> list[GroundFrame]:
    """The frame at ``t`` for each observer: ``drones_of[i]`` is observer ``i``'s target then its other intruders
    (its estimator's order; every observer lists the same drones), ``states`` every drone's state now, ``draw``
    the estimator call that draws detections and the encoder reading for observer 0's frame
    (``SensorEstimator.draw_ground_frame``). ``viewer`` is the observer state the frames' truths are computed
    with: their boxes, visibility and ranges are the ground camera's, but their observer-relative fields
    (``observer``, ``rel_pos_heading``, ...) are ``viewer``'s, for every observer's frame."""
    if any(set(drones) != set(drones_of[0]) for drones in drones_of):
        raise ValueError("drones_of: every observer must list the same drones (its own order)")
    pose = camera.pose()
    seen = {d: compute_truth(t, camera.camera, pose, viewer, d, states[d], exact=True, hide=hide)
            for d in drones_of[0]}  # each drone's exact box once
    frames = [GroundFrame(camera, pose, seen[drones[0]], effects, tuple(seen[d] for d in drones[1:]))
              for drones in drones_of]
    drawn = draw(frames[0])
    first = {tid: d for d, tid in truth_ids(drones_of[0]).items()}
    out = []
    for frame, drones in zip(frames, drones_of, strict=True):
        mine = truth_ids(drones)
        detections = [det if det.truth_id not in first else dataclasses.replace(det, truth_id=mine[first[det.truth_id]])
                      for det in drawn.detections]  # a false alarm (-1) keeps its id
        out.append(dataclasses.replace(frame, drawn=dataclasses.replace(drawn, detections=detections)))
    return out


HAND_OVER_S = 1.0
"""``'least_seen'`` tasking: the head leaves a pair once its observer has had its target in its own view within
this long, for a pair whose observer has not for at least this long."""


def least_seen_pair(current: int, since_seen: Mapping[int, float]) -> int:
    """The pair the head follows next under ``'least_seen'``: ``since_seen`` maps each pair it may follow (live,
    with a belief) to the seconds since its observer last had its target in view. It stays on ``current`` while
    that observer still lacks its target (or no other does), else moves to the pair that has lacked it longest
    (the lower index on a tie). So it is sticky: a pair whose observer never acquires its target keeps the head
    for good, however long the others go without theirs (it needs it most; there is no dwell limit)."""
    if not since_seen:
        return current
    if current in since_seen and since_seen[current] >= HAND_OVER_S:
        return current
    neediest = max(since_seen, key=lambda k: (since_seen[k], -k))
    if current in since_seen and since_seen[neediest] < HAND_OVER_S:
        return current
    return neediest
