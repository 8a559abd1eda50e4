"""The datalink of shared camera measurements (``TeamConfig.datalink``): latency, loss, range, counts."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from cuav_env.envs.team import TeamPursuitEnv
from cuav_env.envs.team_links import Datalink, Message
from cuav_env.team_config import DatalinkConfig, TeamConfig
from perception.tracking import PositionMeasurement
from perception.validation import ConfigError
from policies.scripted import PurePursuit


def _receivers(n: int, fuses: bool = True) -> tuple[list, dict[int, list]]:
    """Fake pipelines that note each arrival's stamp (and take every measurement, or none)."""
    got: dict[int, list] = {k: [] for k in range(n)}

    def perception(k: int) -> SimpleNamespace:
        tracks = SimpleNamespace(accepted_by_source={"teammate": 0})

        def update_teammate(t, ms):
            got[k].append(t)
            tracks.accepted_by_source["teammate"] += len(ms) if fuses else 0
        return SimpleNamespace(update_teammate=update_teammate, tracks=tracks)

    return [SimpleNamespace(perception=perception(k)) for k in range(n)], got


def _message(sender: int, receiver: int, t: float) -> Message:
    m = PositionMeasurement(t, [0.0, 0.0, 30.0], np.eye(3), "teammate", 1, [0.0, 0.0, 0.0])
    return Message(sender, receiver, t, (m,))


def test_a_message_arrives_latency_steps_after_its_frame_and_not_to_a_done_receiver():
    link = Datalink(DatalinkConfig(latency_steps=3))
    link.reset(None)
    estimators, got = _receivers(3)
    here = [np.zeros(3)] * 3
    link.send(5, [_message(0, 1, 0.5), _message(0, 2, 0.5)], here)
    assert link.deliver(5, estimators, [0, 1, 2]) == 0 and link.deliver(6, estimators, [0, 1, 2]) == 0
    assert link.deliver(7, estimators, [0, 1]) == 1  # observer 2 is done by then: its message is dropped
    assert got == {0: [], 1: [0.5], 2: []}
    assert link.received_by(1) == {"sent": 1, "lost": 0, "out_of_range": 0, "delivered": 1, "dropped_done": 0,
                                   "in_flight": 0, "measurements_delivered": 1, "measurements_fused": 1}
    assert link.received_by(2)["dropped_done"] == 1 and link.received_by(0)["sent"] == 0
    link.send(8, [_message(1, 0, 0.6)], here)
    assert link.received_by(0)["in_flight"] == 1
    link.reset(None)  # a new episode: nothing from the last one arrives
    assert link.deliver(10, estimators, [0, 1, 2]) == 0 and link.received_by(0)["sent"] == 0
    deaf, _ = _receivers(1, fuses=False)  # delivered is not fused: the counts tell them apart
    lossless = Datalink()
    lossless.reset(None)
    lossless.send(0, [_message(1, 0, 0.0)], None)
    lossless.deliver(0, deaf, [0])
    assert (lossless.received_by(0)["measurements_delivered"], lossless.received_by(0)["measurements_fused"]) == (1, 0)
    ideal = Datalink()
    ideal.reset(None)
    ideal.send(9, [_message(1, 0, 0.3)], here)
    assert ideal.deliver(9, estimators, [0, 1]) == 1  # the ideal link: the same step (the next estimate)


def test_losses_are_drawn_from_the_links_own_stream_and_range_is_checked_at_sending():
    def delivered(seed: int) -> list[int]:
        link = Datalink(DatalinkConfig(loss_probability=0.3))
        link.reset(np.random.default_rng(seed))
        estimators, got = _receivers(2)
        for step in range(2000):
            link.send(step, [_message(0, 1, step / 30.0)], [np.zeros(3), np.zeros(3)])
            link.deliver(step, estimators, [0, 1])
        counts = link.received_by(1)
        assert counts["sent"] == 2000 and counts["lost"] + counts["delivered"] == 2000
        return [round(t * 30) for t in got[1]]

    first = delivered(4)
    assert 0.66 < len(first) / 2000 < 0.74 and first == delivered(4) and first != delivered(5)

    def pattern(other_traffic: bool) -> list[int]:  # 0 -> 1's losses, with or without 1 -> 0's messages
        link = Datalink(DatalinkConfig(loss_probability=0.5))
        link.reset(np.random.default_rng(7))
        estimators, got = _receivers(2)
        for step in range(300):
            extra = [_message(1, 0, step / 30.0)] if other_traffic and step % 3 else []
            link.send(step, [_message(0, 1, step / 30.0), *extra], [np.zeros(3), np.zeros(3)])
            link.deliver(step, estimators, [0, 1])
        return [round(t * 30) for t in got[1]]

    assert pattern(True) == pattern(False)  # common random numbers: another pair's traffic shifts nothing
    link = Datalink(DatalinkConfig(max_range_m=100.0))
    link.reset(None)
    estimators, got = _receivers(3)
    link.send(0, [_message(0, 1, 0.0), _message(0, 2, 0.0)],
              [np.zeros(3), np.array([60.0, 80.0, 0.0]), np.array([60.0, 80.1, 0.0])])  # 100 m and just beyond
    link.deliver(0, estimators, [0, 1, 2])
    assert got[1] == [0.0] and got[2] == [] and link.received_by(2)["out_of_range"] == 1
    with pytest.raises(ValueError, match="rng"):
        Datalink(DatalinkConfig(loss_probability=0.1)).reset(None)
    with pytest.raises(ValueError, match="positions"):
        link.send(1, [_message(0, 1, 0.0)], None)


def test_the_link_is_configured_by_preset_or_fields_and_refused_without_sharing():
    sharing = {"share_detections": True, "env": {"perception": "surrogate"}}
    assert TeamConfig.from_dict({**sharing, "datalink": "degraded"}).datalink == DatalinkConfig(6, 0.2, 300.0)
    assert TeamConfig.from_dict({**sharing, "datalink": {"latency_steps": 4}}).datalink.latency_steps == 4
    assert TeamConfig.from_dict(sharing).datalink.is_ideal
    for bad, field in (({"latency_steps": 0}, "datalink.latency_steps"), ({"latency_steps": 61},
                                                                          "datalink.latency_steps"),
                       ({"loss_probability": 1.0},
                                                                          "datalink.loss_probability"),
                       ({"max_range_m": -1.0}, "datalink.max_range_m"), ("lossy", "datalink")):
        with pytest.raises(ConfigError) as err:
            TeamConfig.from_dict({**sharing, "datalink": bad})
        assert err.value.field == field
    with pytest.raises(ConfigError, match="datalink: is not allowed without share_detections"):
        TeamConfig.from_dict({"datalink": "degraded"})


def test_a_late_lossy_link_in_the_team_delivers_late_measurements_that_still_fuse():
    env = TeamPursuitEnv(targets=["phantom", "phantom"], share_detections=True,
                         datalink={"latency_steps": 4, "loss_probability": 0.5},
                         env={"perception": "surrogate", "scenario": "chase"})
    try:
        obs, _ = env.reset(seed=1000)
        arrivals = []
        receive = env.seats[1].estimator.perception.update_teammate
        env.seats[1].estimator.perception.update_teammate = lambda t, ms: (arrivals.append((env._steps, t)),
                                                                           receive(t, ms))[1]
        chase = {a: PurePursuit() for a in env.agents}
        for _ in range(90):
            obs, _, _, _, _ = env.step({a: chase[a](obs[a]) for a in env.agents})
        counts = env.datalink.received_by(1)
        teammate = sum(tr.updates_by_source["teammate"] for tr in env.seats[1].estimator.perception.tracks.tracks)
    finally:
        env.close()
    assert counts["sent"] >= 80 and 0.3 < counts["lost"] / counts["sent"] < 0.7
    assert len(arrivals) == counts["delivered"]
    for step, t in arrivals:  # the frame stamped t is the estimate of step 30 t + 1; it is fused 4 steps after t
        assert step - round(t * 30) == 4  # (the ideal link: 1, the next step's estimate)
    assert teammate > 0  # late measurements are fused at their own time stamps (the filters re-order them)


def test_the_team_evaluation_takes_the_link_from_its_flags_and_reports_its_messages(tmp_path, capsys):
    import json

    from cuav_cli.main import main

    js = tmp_path / "team.json"
    run = ["evaluate", "team", "--perception", "surrogate", "--episodes", "1", "--seconds", "2", "--json", str(js),
           "--out", str(tmp_path / "figs")]
    assert main([*run, "--share-detections", "--datalink", "degraded", "--link-loss", "0.5"]) == 0
    result = json.loads(js.read_text())
    assert result["config"]["team_options"]["datalink"] == {"preset": "degraded", "loss_probability": 0.5}
    link = result["datalink"]
    assert link["sent"] == sum(e["datalink"]["sent"] for e in result["episodes"]) > 0
    assert link["delivered_fraction"] == pytest.approx(link["delivered"] / link["sent"])
    assert 0 < link["measurements_fused"] <= link["measurements_delivered"]
    assert link["sent"] == sum(link[k] for k in ("lost", "out_of_range", "delivered", "dropped_done", "in_flight"))
    assert "shared camera messages:" in capsys.readouterr().out
    assert main([*run, "--link-latency-steps", "3"]) == 2  # no sharing: nothing to carry
    assert "datalink: is not allowed without share_detections" in capsys.readouterr().err


def test_a_late_teammate_hit_fuses_but_does_not_undo_the_misses_counted_after_its_frame():
    from perception.tracking import TrackManager, TrackManagerConfig

    manager = TrackManager(TrackManagerConfig(initiate_from=("camera", "radar"), confirm_m=1, confirm_n=1))

    def at(t: float, source: str) -> PositionMeasurement:
        return PositionMeasurement(t, [10.0 * t, 0.0, 30.0], np.eye(3), source, 1, None)

    for k in range(10):
        manager.step(k * 0.1, [at(k * 0.1, "camera")])
    (track,) = manager.tracks
    for k in range(10, 13):  # the own camera misses three frames
        manager.step(k * 0.1, [])
    assert track.consecutive_misses == 3
    manager.step(0.95, [at(0.95, "teammate")], lambda x: False)  # a teammate's frame from before the misses
    assert track.updates_by_source["teammate"] == 1 and manager.accepted_by_source["teammate"] == 1
    assert track.consecutive_misses == 3
    manager.step(1.25, [at(1.25, "teammate")], lambda x: False)  # one from after them: a hit
    assert track.consecutive_misses == 0  # (the first camera measurement started the track: 9 updates after it)
    assert manager.accepted_by_source == {**manager.accepted_by_source, "camera": 9, "teammate": 2}


def _loss_matrix(config: DatalinkConfig, steps: int, seed: int, observers: int = 3) -> np.ndarray:
    """How many of each step's two messages to observer 1 (from 0 and from 2) were lost, one entry per step."""
    link = Datalink(config)
    link.reset(np.random.default_rng(seed))
    here = [np.zeros(3)] * observers
    lost = []
    for step in range(steps):
        before = link.received_by(1)["lost"]
        link.send(step, [_message(0, 1, step / 30), _message(2, 1, step / 30)], here)
        link.deliver(step, _receivers(observers)[0], list(range(observers)))
        after = link.counts[1]
        lost.append(after.lost - before)
    return np.array(lost)


def _runs(lost: np.ndarray) -> list[int]:
    """Lengths of the runs of consecutive lost messages on one pair's link."""
    runs, n = [], 0
    for x in lost:
        if x:
            n += 1
        elif n:
            runs.append(n)
            n = 0
    return runs + ([n] if n else [])


def test_fades_lose_the_same_share_in_long_runs_and_the_shortest_fade_is_the_independent_link():
    p = 0.2
    iid = DatalinkConfig(loss_probability=p)
    # the chain whose mean run is that of independent losses draws the very same losses from the same stream
    shortest = DatalinkConfig(loss_probability=p, burst_length_steps=1.0 / (1.0 - p))
    assert np.array_equal(_loss_matrix(iid, 400, seed=3), _loss_matrix(shortest, 400, seed=3))

    def one_pair(config):  # observer 0 -> 1 only, over a long episode
        link = Datalink(config)
        link.reset(np.random.default_rng(11))
        here = [np.zeros(3)] * 2
        out = []
        for step in range(20_000):
            lost = link.counts.get(1).lost if 1 in link.counts else 0
            link.send(step, [_message(0, 1, 0.0)], here)
            out.append(link.counts[1].lost - lost)
            link._queue.clear()
        return np.array(out)

    fading = one_pair(DatalinkConfig(loss_probability=p, burst_length_steps=20.0))
    independent = one_pair(iid)
    assert 0.15 < fading.mean() < 0.25 and 0.18 < independent.mean() < 0.22  # the same share lost...
    assert 15.0 < np.mean(_runs(fading)) < 26.0  # ...in fades of 20 steps on average
    assert np.mean(_runs(independent)) == pytest.approx(1.0 / (1.0 - p), rel=0.08)  # against 1.25 independently
    # each pair's chain starts in its stationary distribution: the first message is lost with p, not never
    first = []
    for seed in range(3000):
        link = Datalink(DatalinkConfig(loss_probability=p, burst_length_steps=20.0))
        link.reset(np.random.default_rng(seed))
        link.send(0, [_message(0, 1, 0.0)], [np.zeros(3)] * 2)
        first.append(link.counts[1].lost)
    assert 0.17 < np.mean(first) < 0.23


def test_a_fading_link_is_a_preset_a_flag_and_refuses_fades_shorter_than_independent_losses():
    sharing = {"share_detections": True, "env": {"perception": "surrogate"}}
    fading = TeamConfig.from_dict({**sharing, "datalink": "fading"}).datalink
    assert fading == DatalinkConfig(6, 0.2, 300.0, 15.0)
    to_bad, to_good = fading.fade_transitions()
    assert to_good == pytest.approx(1 / 15) and to_bad / (to_bad + to_good) == pytest.approx(0.2)  # bad 20 % of steps
    assert DatalinkConfig(loss_probability=0.2).fade_transitions() is None
    for bad, says in (({"loss_probability": 0.2, "burst_length_steps": 1.1}, "give at least 1.25"),
                      ({"burst_length_steps": 5.0}, "loss_probability 0"),
                      ({"loss_probability": 0.2, "burst_length_steps": 0.5}, "burst_length_steps")):
        with pytest.raises(ConfigError, match=says) as err:
            TeamConfig.from_dict({**sharing, "datalink": bad})
        assert err.value.field == "datalink.burst_length_steps"
    from cuav_cli.team_cmd import datalink_options

    flags = SimpleNamespace(datalink="degraded", link_latency_steps=None, link_loss=None, link_range=None,
                            link_burst_steps=12.0)
    assert datalink_options(flags) == {"preset": "degraded", "burst_length_steps": 12.0}
