"""A team's shared sensors (TeamPursuitEnv): one ground pan-tilt camera read by every pipeline and whom its head
follows, and observers sharing their camera measurements over a datalink (``share_detections``)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cuav_env.config import ConfigError
from cuav_env.envs.team import TeamPursuitEnv
from cuav_env.estimation import TARGET_ID
from cuav_env.team_config import TeamConfig
from policies.scripted import PurePursuit

HOVER = np.zeros(4, dtype=np.float32)


def test_evaluate_team_with_the_ground_camera_counts_whom_it_followed(tmp_path, capsys):
    import json

    from cuav_cli.main import main

    js = tmp_path / "team.json"
    args = ["evaluate", "team", "--targets", "phantom", "phantom", "--scenarios", "radar_cue", "--episodes", "1",
            "--seconds", "4", "--perception", "classical", "--ground-camera", "default", "--json", str(js),
            "--out", str(tmp_path / "fig")]
    assert main([*args, "--ground-camera-follows", "1"]) == 0
    followed = json.loads(js.read_text())["by_observer"]
    assert (followed["0"]["ground_camera_followed_fraction"], followed["1"]["ground_camera_followed_fraction"]) \
        == (0.0, 1.0)
    assert "the ground camera followed: observer_0 0.000, observer_1 1.000 of the steps" in capsys.readouterr().out
    assert main([*args, "--ground-camera-follows", "least_seen"]) == 0
    followed = json.loads(js.read_text())["by_observer"]
    assert followed["0"]["ground_camera_followed_fraction"] + followed["1"]["ground_camera_followed_fraction"] \
        == pytest.approx(1.0)
    assert main([*args, "--share-detections", "--seconds", "2"]) == 0
    assert json.loads(js.read_text())["config"]["team_options"]["share_detections"] is True
    assert main([*args, "--ground-camera-follows", "2"]) == 2
    assert "ground_camera_follows: 2 is not allowed with 2 targets" in capsys.readouterr().err


def test_every_observer_reads_the_one_ground_cameras_frames_with_its_own_truth_ids():
    """radar_cue, two targets far out: one ground camera, its head on pair 1's belief; at each frame both pipelines
    get the same detections, the target of one being the other's intruder, and the head ends on target 1."""
    from cuav_env.estimation import OTHER_TARGET_ID0

    env = TeamPursuitEnv(targets=["phantom", "phantom"], ground_camera_follows=1,
                         env={"perception": "classical", "scenario": "radar_cue", "ground_camera": "default",
                              "render_mode": "rgb_array", "render_size": [64, 36]})
    env.reset(seed=3)
    frames, pairs = 0, set()
    for _ in range(300):
        _, _, _, _, infos = env.step(dict.fromkeys(env.agents, HOVER))
        a, b = (seat.estimator.last_inputs.ground for seat in env.seats)
        assert (a is None) == (b is None)
        if a is None:
            continue
        frames += 1
        assert a.t == b.t and a.reading == b.reading
        assert [d.box for d in a.detections] == [d.box for d in b.detections]
        pairs |= {(da.truth_id, db.truth_id) for da, db in zip(a.detections, b.detections, strict=True)}
    assert frames == 100  # 10 frames/s over 10 s
    assert (OTHER_TARGET_ID0, TARGET_ID) in pairs and pairs <= {(TARGET_ID, OTHER_TARGET_ID0),
                                                                (OTHER_TARGET_ID0, TARGET_ID), (-1, -1)}
    gc, states = env.team.ground_camera, env._states
    bearing = [math.atan2(*(np.asarray(states[t].position) - gc.position)[1::-1]) for t in env.team.targets]
    assert abs(gc.pan - bearing[1]) < math.radians(1.0) < abs(gc.pan - bearing[0])
    assert infos["observer_1"]["ground_camera"]["frame"]["in_view"]
    assert infos["observer_0"]["ground_camera"]["pan_deg"] == infos["observer_1"]["ground_camera"]["pan_deg"]
    frame = env.render()  # the two onboard views, then the ground camera's frame, its fourth tile empty
    assert frame.shape == (72, 128, 3) and frame[36:, :64].max() > 0 and frame[36:, 64:].max() == 0
    env.close()


def test_least_seen_tasking_keeps_a_needy_pair_and_hands_over_to_the_neediest():
    from cuav_env.envs.team_ground import HAND_OVER_S, least_seen_pair

    long, short = HAND_OVER_S + 2.0, HAND_OVER_S / 2
    assert least_seen_pair(0, {0: long, 1: long + 5.0}) == 0  # its observer still lacks the target: stays
    assert least_seen_pair(0, {0: short, 1: long, 2: long + 1.0}) == 2  # seen again: to the one lacking it longest
    assert least_seen_pair(0, {0: short, 1: short + 0.1}) == 0  # nobody needs it more
    assert least_seen_pair(1, {0: long, 2: long}) == 0  # pair 1 done or without a belief: the neediest, lower index
    assert least_seen_pair(1, {0: short}) == 0
    assert least_seen_pair(1, {}) == 1  # no belief anywhere: the head holds


def test_least_seen_moves_the_head_to_the_pair_whose_observer_lacks_its_target():
    """radar_cue: observer 0 chases and acquires its target; observer 1 hovers and never does. The head starts on
    pair 0, hands over once observer 0 has its own view, and ends on target 1."""
    env = TeamPursuitEnv(targets=["phantom", "phantom"], ground_camera_follows="least_seen",
                         env={"perception": "classical", "scenario": "radar_cue", "ground_camera": "default"})
    obs, infos = env.reset(seed=4)
    chase = PurePursuit()
    follows, seen = [], []
    for _ in range(450):
        obs, _, _, _, infos = env.step({"observer_0": chase(obs["observer_0"]), "observer_1": HOVER})
        follows.append(infos["observer_0"]["ground_camera"]["follows"])
        seen.append((infos["observer_0"]["estimate"]["in_view"], infos["observer_1"]["estimate"]["in_view"]))
    first_seen = next(k for k, (a, _) in enumerate(seen) if a)
    hand_over = follows.index("observer_1")
    assert not any(b for _, b in seen) and set(follows[:hand_over]) == {"observer_0"}
    assert first_seen <= hand_over <= first_seen + 2 and set(follows[hand_over:]) == {"observer_1"}
    gc, states = env.team.ground_camera, env._states
    bearing = [math.atan2(*(np.asarray(states[t].position) - gc.position)[1::-1]) for t in env.team.targets]
    assert abs(gc.pan - bearing[1]) < math.radians(1.0) < abs(gc.pan - bearing[0])
    env.close()


def test_a_ground_frame_is_relabelled_drone_by_drone_for_every_observer():
    """Three pairs and an intruder: each observer lists the others in its own order, so a detection's id is a
    permutation, not a swap; every observer's copy of a detection must name the same drone."""
    from cuav_env.envs.team_ground import shared_ground_frames, truth_ids
    from cuav_env.estimation import other_target_id
    from cuav_env.sensor_inputs import GroundCameraInput
    from perception.types import Detection

    env = TeamPursuitEnv(targets=["phantom", "mavic", "inspire"], env={
        "perception": "classical", "ground_camera": "default", "other_targets": ["fpv"]})
    env.reset(seed=1)
    team, gc = env.team, env.team.ground_camera
    ids0 = [TARGET_ID, *(other_target_id(k) for k in range(3)), -1]  # observer 0's: its target, 3 others, a false alarm

    def draw(frame):
        dets = [Detection((10.0 * k, 0.0, 10.0 * k + 5.0, 5.0), 0.9, frame.truth.t, tid) for k, tid in enumerate(ids0)]
        return GroundCameraInput(frame.truth.t, dets, gc.reading(frame.truth.t), gc.intrinsics)

    drones_of = [team.seen_by(i) for i in range(3)]
    frames = shared_ground_frames(gc, draw, env.world.time, None, drones_of, env._states,
                                  env._states[team.observers[0]], env.world.hidden)
    drone_of = [{tid: d for d, tid in truth_ids(drones).items()} for drones in drones_of]
    for k, det0 in enumerate(frames[0].drawn.detections):
        named = [frames[i].drawn.detections[k].truth_id for i in range(3)]
        if det0.truth_id == -1:
            assert named == [-1, -1, -1]
        else:
            assert len({drone_of[i][named[i]] for i in range(3)}) == 1
    assert [d.truth_id for d in frames[2].drawn.detections] == [other_target_id(0), other_target_id(1), TARGET_ID,
                                                                other_target_id(2), -1]
    with pytest.raises(ValueError, match="every observer must list the same drones"):
        shared_ground_frames(gc, draw, env.world.time, None, [drones_of[0], drones_of[1][:2]], env._states,
                             env._states[team.observers[0]], env.world.hidden)
    env.close()


def test_when_the_followed_observer_is_done_the_head_goes_to_another_pair():
    env = TeamPursuitEnv(targets=["phantom", "phantom"], max_steps=90,
                         env={"perception": "classical", "ground_camera": "default", "lost_timeout_s": 0.5})
    obs, _ = env.reset(seed=4)
    chase = PurePursuit()
    back = np.array([0.0, 0.0, 0.0, 1.0], dtype=np.float32)  # observer_0 spins away from its target and is lost
    follows, done_frame_t = [], []
    for _ in range(90):
        if not env.agents:
            break
        acts = {a: (back if a == "observer_0" else chase(obs[a])) for a in env.agents}
        obs, _, term, _, infos = env.step(acts)
        follows.append(infos["observer_1"]["ground_camera"]["follows"])
        if "observer_0" not in env.agents:
            done_frame_t.append(env.seats[0].ground_frame.truth.t)
    lost_at = next(k for k, f in enumerate(follows) if f == "observer_1")
    assert set(follows[:lost_at]) == {"observer_0"} and set(follows[lost_at:]) == {"observer_1"}
    assert env.seats[0].done and infos["observer_1"]["ground_camera"]["pointing"]
    assert done_frame_t[-1] > done_frame_t[0]  # the done observer's frames go on (the render shows the latest)
    env.close()


def test_shared_detections_reach_every_other_pipeline_relabelled_and_only_when_asked():
    from cuav_env.estimation import OTHER_TARGET_ID0

    def fly(share):
        env = TeamPursuitEnv(targets=["phantom", "phantom"], share_detections=share,
                             env={"perception": "surrogate", "scenario": "chase"})
        obs, _ = env.reset(seed=1000)
        sent, got = [], []
        receive = env.seats[1].estimator.perception.update_teammate
        env.seats[1].estimator.perception.update_teammate = lambda t, ms: (got.append((t, ms)), receive(t, ms))[1]
        chase = {a: PurePursuit() for a in env.agents}
        for _ in range(60):
            obs, _, _, _, _ = env.step({a: chase[a](obs[a]) for a in env.agents})
            inputs = env.seats[0].estimator.last_inputs
            if inputs.result is not None and inputs.result.observations:
                sent.append((inputs.frame.t, [o.measurement for o in inputs.result.observations]))
        teammate = sum(tr.updates_by_source["teammate"] for tr in env.seats[1].estimator.perception.tracks.tracks)
        env.close()
        return sent, got, teammate

    sent, got, teammate = fly(True)
    assert len(sent) >= 50 and len(got) == len(sent) and teammate > 0
    for (t_sent, ms_sent), (t_got, ms_got) in zip(sent, got, strict=True):
        assert t_sent == t_got and len(ms_sent) == len(ms_got)
        for a, b in zip(ms_sent, ms_got, strict=True):
            np.testing.assert_array_equal(a.z, b.z)
            np.testing.assert_array_equal(a.R, b.R)
            np.testing.assert_array_equal(a.origin, b.origin)  # the bearing gate needs the sender's camera
            assert b.source == "teammate" and b.truth_id == {TARGET_ID: OTHER_TARGET_ID0, OTHER_TARGET_ID0: TARGET_ID,
                                                            -1: -1}[a.truth_id]
    _, got, teammate = fly(False)
    assert got == [] and teammate == 0
    with pytest.raises(ConfigError, match="share_detections: True is not allowed with env.perception 'oracle'"):
        TeamConfig.from_dict({"share_detections": True})


def test_the_relay_sends_every_measurement_to_every_other_live_observer_drone_by_drone():
    """Three observers and an intruder (each lists the others in its own order: a permutation, not a swap);
    the done observer 2 neither sends nor receives."""
    from types import SimpleNamespace

    from cuav_env.envs.team_links import relay_camera_measurements
    from cuav_env.estimation import other_target_id
    from perception.tracking import PositionMeasurement

    drones = ["t0", "t1", "t2", "intruder"]
    drones_of = [("t0", "t1", "t2", "intruder"), ("t1", "t0", "t2", "intruder"), ("t2", "t0", "t1", "intruder")]
    received: dict[int, list] = {0: [], 1: [], 2: []}

    def estimator(k, seen):  # seen: the drones observer k's frame measured (its ids), -1 a false alarm
        ids = {d: TARGET_ID if n == 0 else other_target_id(n - 1) for n, d in enumerate(drones_of[k])}
        ms = [PositionMeasurement(0.5, [float(n), 0.0, 30.0], np.eye(3), "camera", ids.get(d, -1), [0.0, 0.0, 0.0])
              for n, d in enumerate(seen)]
        perception = SimpleNamespace(config=SimpleNamespace(own_position_error="camera"),
                                     tracks=SimpleNamespace(accepted_by_source={"teammate": 0}),
                                     update_teammate=lambda t, got: received[k].extend((t, m) for m in got))
        return SimpleNamespace(perception=perception, last_inputs=SimpleNamespace(
            frame=SimpleNamespace(t=0.5), result=SimpleNamespace(observations=[SimpleNamespace(measurement=m)
                                                                              for m in ms])))

    estimators = [estimator(0, ["t1", "intruder", "clutter"]), estimator(1, ["t0"]), estimator(2, ["t0", "t1"])]
    assert relay_camera_measurements(estimators, drones_of, live=[0, 1]) == 4
    name = [{(TARGET_ID if n == 0 else other_target_id(n - 1)): d for n, d in enumerate(ds)} for ds in drones_of]
    assert [(t, name[1].get(m.truth_id, "clutter"), m.source) for t, m in received[1]] == [
        (0.5, "t1", "teammate"), (0.5, "intruder", "teammate"), (0.5, "clutter", "teammate")]
    assert [name[0][m.truth_id] for _, m in received[0]] == ["t0"] and received[2] == []
    assert set(drones) == set(drones_of[2])
