"""One observer per target in one airspace (TeamPursuitEnv, SPEC §6's S1/S3/S4): the PettingZoo API, config
errors, starts, seeding, each observer on its own target, collisions between observers, done agents."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

from cuav_env.config import ConfigError
from cuav_env.envs.intruders import MIN_SEPARATION_M
from cuav_env.envs.team import TeamPursuitEnv
from cuav_env.estimation import TARGET_ID
from cuav_env.scenarios.flight_plan import write_flight_plan
from cuav_env.team_config import MAX_PAIRS, TeamConfig
from policies.scripted import PurePursuit

HOVER = np.zeros(4, dtype=np.float32)


def test_passes_the_pettingzoo_parallel_api_test():
    env = TeamPursuitEnv(targets=["phantom", "mavic"])
    with pytest.warns(UserWarning, match=r"options \['options'\] ignored; it takes none"):
        parallel_api_test(env, num_cycles=40)
    env.close()


@pytest.mark.parametrize(("options", "match"), [
    ({"targets": []}, r"targets: 0 targets are not allowed; give 1 to 5"),
    ({"targets": ["phantom"] * (MAX_PAIRS + 1)}, r"targets: 6 targets are not allowed"),
    ({"targets": ["phantom", "dji"]}, r"targets\[1\].model: 'dji' is not allowed"),
    ({"env": {"target": {"model": "fpv"}}}, r"env.target: is not allowed in a team"),
    ({"ground_camera_follows": 2, "env": {"perception": "surrogate", "ground_camera": "default"}},
     r"ground_camera_follows: 2 is not allowed with 2 targets; give a pair index 0 to 1"),
    ({"ground_camera_follows": 1}, r"ground_camera_follows: 1 is not allowed without env.ground_camera"),
    ({"ground_camera_follows": "least_seen"}, r"ground_camera_follows: 'least_seen' is not allowed without"),
    *(({"ground_camera_follows": v}, rf"ground_camera_follows: {v!r} is not allowed; give a pair index 0 to 4 or "
                                     r"'least_seen'") for v in (-1, True, "nearest", 1.5)),
    ({"env": {"ground_camera": "default"}}, r"env.ground_camera: a ground camera is not allowed with "
                                            r"perception='oracle'"),
    ({"env": {"perception": "telepathy"}}, r"env.perception: 'telepathy' is not allowed"),
    ({"spacing_m": 50.0, "spread_m": 30.0}, r"spread_m: 30.0 is not allowed below spacing_m 50.0"),
    ({"env": {"other_targets": ["fpv"] * 9}}, r"env.other_targets: 9 intruders beside 2 targets"),
    ({"pairs": 2}, r"pairs: unknown option; allowed: \['targets'"),
])
def test_bad_team_config_names_the_field(options, match):
    with pytest.raises(ConfigError, match=match):
        TeamConfig.from_dict(options)


def test_two_targets_may_not_fly_one_curve(tmp_path):
    plan = str(write_flight_plan(tmp_path / "plan.txt", {1: np.array([[0.0, 0.0, 30.0], [50.0, 0.0, 30.0]])}))
    with pytest.raises(ConfigError, match=r"targets\[1\].flight_plan_curve: 1 is not allowed: another target or "
                                          r"intruder flies that curve of that file"):
        TeamConfig.from_dict({"targets": [{"flight_plan": plan}, {"flight_plan": plan}]})
    with pytest.raises(ConfigError, match=r"env.other_targets\[0\].flight_plan_curve: 1 is not allowed"):
        TeamConfig.from_dict({"targets": [{"flight_plan": plan}, "fpv"],
                              "env": {"other_targets": [{"model": "mavic", "flight_plan": plan}]}})


def test_each_observer_sees_the_other_targets_as_intruders():
    cfg = TeamConfig.from_dict({"targets": ["phantom", "mavic", "fpv"], "env": {"other_targets": ["inspire"]}})
    assert [c.target.model for c in map(cfg.observer_config, range(3))] == ["phantom", "mavic", "fpv"]
    assert [t.model for t in cfg.observer_config(1).other_targets] == ["phantom", "fpv", "inspire"]
    assert [t.model for t in cfg.world_config().other_targets] == ["mavic", "fpv", "inspire"]
    assert TeamConfig.from_dict(cfg.to_dict()) == cfg


def _positions(infos):
    obs = [np.asarray(i["truth"]["observer_position"]) for i in infos.values()]
    tgt = [np.asarray(i["truth"]["target_position"]) for i in infos.values()]
    return obs, tgt


@pytest.mark.parametrize("scenario", ["chase", "radar_cue"])
def test_pairs_start_apart_and_reproduce_with_their_seed(scenario):
    env = TeamPursuitEnv(targets=["phantom", "mavic", "quadrotor"], spacing_m=40.0,
                         env={"scenario": scenario, "other_targets": ["fpv", "inspire"]})
    for seed in range(4):
        _, infos = env.reset(seed=seed)
        obs, tgt = _positions(infos)
        intruders = [np.asarray(o["target_position"]) for o in infos["observer_0"]["other_targets"][2:]]
        assert len(intruders) == 2
        for q in intruders:  # env.other_targets start clear of every pair, not only of pair 0 (whose preset wedge
            # may be too small for them all: then each keeps its farthest draw, place_intruders' rule)
            assert all(np.linalg.norm(q - d) >= MIN_SEPARATION_M for d in [*obs[1:], *tgt[1:]])
        for a in range(3):
            for b in range(a + 1, 3):
                assert np.linalg.norm(obs[a] - obs[b]) >= 40.0
            for d in [*obs[:a], *obs[a + 1:], *tgt[:a], *tgt[a + 1:]]:
                assert np.linalg.norm(tgt[a] - d) >= MIN_SEPARATION_M
            assert np.linalg.norm(obs[a][:2] - obs[0][:2]) <= env.config.spread_m + 1e-9
        lo, hi = env.scenario.range_m  # each target is drawn from the preset relative to its own observer
        assert all(lo - 1e-6 <= np.linalg.norm((t - o)[:2]) <= hi + 1e-6 for o, t in zip(obs, tgt, strict=True))
    _, first = env.reset(seed=2)
    _, again = env.reset(seed=2)
    assert [p.tolist() for ps in _positions(first) for p in ps] == [p.tolist() for ps in _positions(again) for p in ps]
    env.close()


def _run(env, seed, steps, policy_for):
    obs, infos = env.reset(seed=seed)
    policies = {a: policy_for(a) for a in env.possible_agents}
    history = []
    for _ in range(steps):
        if not env.agents:
            break
        obs, rewards, term, trunc, infos = env.step({a: policies[a](obs[a]) for a in env.agents})
        history.append((obs, rewards, infos))
    return history


def test_a_seeded_episode_repeats_step_for_step():
    """In a fresh env and after another episode in the same env: nothing carries over between episodes."""
    env = TeamPursuitEnv(targets=["phantom", "mavic"], env={"perception": "surrogate", "scenario": "evasive"})
    a = _run(env, 7, 40, lambda a: PurePursuit())
    _run(env, 8, 40, lambda a: PurePursuit())
    b = _run(env, 7, 40, lambda a: PurePursuit())
    env.close()
    fresh = TeamPursuitEnv(targets=["phantom", "mavic"], env={"perception": "surrogate", "scenario": "evasive"})
    c = _run(fresh, 7, 40, lambda a: PurePursuit())
    fresh.close()
    assert len(a) == len(b) == len(c) == 40
    for (oa, ra, _), (ob, rb, _), (oc, rc, _) in zip(a, b, c, strict=True):
        assert ra == rb == rc
        for agent in oa:
            np.testing.assert_array_equal(oa[agent], ob[agent])
            np.testing.assert_array_equal(oa[agent], oc[agent])


def test_one_pairs_draws_do_not_shift_anothers():
    """Pair 1 flies on its own stream: whatever observer 0 does, observer 1's sensor noise and its target's
    manoeuvres on a seed stay the same (surrogate: its range draws; evasive: the target reacts to its observer)."""
    def run(first):
        env = TeamPursuitEnv(targets=["phantom", "mavic"], env={"perception": "surrogate", "scenario": "chase"})
        chase = {a: PurePursuit() for a in env.possible_agents}
        obs, _ = env.reset(seed=11)
        out = []
        for _ in range(60):
            obs, _, _, _, infos = env.step({"observer_0": first, "observer_1": chase["observer_1"](obs["observer_1"])})
            out.append((obs["observer_1"], infos["observer_1"]["truth"]["target_position"]))
        env.close()
        return out

    a, b = run(HOVER), run(np.array([0.5, 0.3, 0.2, -0.4], dtype=np.float32))
    for (oa, ta), (ob, tb) in zip(a, b, strict=True):
        np.testing.assert_array_equal(oa, ob)
        assert ta == tb


def test_every_observer_follows_its_own_target_among_the_others():
    """Surrogate perception, pure pursuit on each: every observer's track is on its own target (truth id 1),
    its belief within a few metres of it, and it closes into the stand-off band."""
    env = TeamPursuitEnv(targets=["phantom", "phantom", "mavic"], env={"perception": "surrogate"})
    history = _run(env, 1001, 450, lambda a: PurePursuit())
    env.close()
    assert len(history) == 450
    for agent in env.possible_agents:
        infos = [h[2][agent] for h in history[150:]]
        tracked = [i for i in infos if i["estimate"]["has_track"]]
        assert len(tracked) > 0.9 * len(infos)
        assert all(i["estimate"]["truth_id"] == TARGET_ID for i in tracked)
        err = [math.dist(i["estimate"]["position"], i["truth"]["target_position"]) for i in tracked]
        assert float(np.sqrt(np.mean(np.square(err)))) < 5.0
        assert 10.0 < infos[-1]["truth"]["distance"] < 45.0
        assert [o["model"] for o in infos[-1]["other_targets"]] == (
            ["phantom", "mavic"] if agent != "observer_2" else ["phantom", "phantom"])


def test_observers_collide_with_each_other_and_a_done_observer_leaves():
    env = TeamPursuitEnv(targets=["phantom", "phantom"])
    env.reset(seed=0)
    first = env.team.observers[0].read_state()
    env.team.observers[1].reset(tuple(np.asarray(first.position) + [0.2, 0.0, 0.0]), 0.0)
    _, rewards, term, trunc, infos = env.step(dict.fromkeys(env.agents, HOVER))
    assert infos["observer_0"]["crash"] == infos["observer_1"]["crash"] == "collision"
    assert infos["observer_0"]["collided_with"] == "observer_1" and infos["observer_1"]["collided_with"] == "observer_0"
    assert term == {"observer_0": True, "observer_1": True} and env.agents == []
    assert rewards["observer_0"] < 0  # the crash penalty
    with pytest.raises(ValueError, match=r"step: every observer is done; call reset\(\)"):
        env.step({})
    env.reset(seed=0)
    assert env.agents == ["observer_0", "observer_1"]
    with pytest.raises(ValueError, match=r"\['observer_2'\] not allowed, \['observer_1'\] missing"):
        env.step({"observer_0": HOVER, "observer_2": HOVER})
    before = env.team.observers[0].read_state().position
    with pytest.raises(ValueError, match=r"actions\['observer_1'\]: \[1, 2\] is not allowed; expected 4 finite"):
        env.step({"observer_0": HOVER, "observer_1": [1, 2]})
    assert env.team.observers[0].read_state().position == before  # nothing moved
    env.close()


def test_a_lost_observer_is_done_while_the_other_flies_on():
    env = TeamPursuitEnv(targets=["phantom", "phantom"], max_steps=60, env={"lost_timeout_s": 0.5})
    obs, _ = env.reset(seed=4)
    chase = PurePursuit()
    back = np.array([0.0, 0.0, 0.0, 1.0], dtype=np.float32)  # observer_0 spins away from its target
    done_at = None
    for step in range(60):
        acts = {a: (back if a == "observer_0" else chase(obs[a])) for a in env.agents}
        obs, _, term, trunc, infos = env.step(acts)
        if term.get("observer_0"):
            done_at = step
            assert infos["observer_0"]["lost"]
        if done_at is not None and step > done_at:
            assert "observer_0" not in obs and "observer_1" in obs
            assert env.agents == (["observer_1"] if step < 59 else [])
    assert done_at is not None
    assert trunc == {"observer_1": True} and env.agents == []  # max_steps truncates the one still flying


def test_two_curves_of_a_drawn_plan_are_two_pairs(tmp_path):
    a = np.array([[0.0, 0.0, 30.0], [80.0, 0.0, 30.0]])
    plan = str(write_flight_plan(tmp_path / "plan.txt", {1: a, 2: a + [0.0, 60.0, 5.0]}))
    env = TeamPursuitEnv(targets=[{"flight_plan": plan}, {"model": "mavic", "flight_plan": plan,
                                                          "flight_plan_curve": 2}])
    _, infos = env.reset(seed=0)
    assert infos["observer_0"]["truth"]["target_position"] == pytest.approx([0.0, 0.0, 30.0], abs=0.01)
    assert infos["observer_1"]["truth"]["target_position"] == pytest.approx([0.0, 60.0, 35.0], abs=0.01)
    # each observer starts behind its own curve's first point, facing along it
    assert infos["observer_1"]["truth"]["observer_position"][:2] == pytest.approx([-30.0, 60.0], abs=0.01)
    env.close()


def test_render_tiles_every_observers_view():
    env = TeamPursuitEnv(targets=["phantom", "mavic", "fpv"], env={"render_mode": "rgb_array",
                                                                   "render_size": [64, 36]})
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (72, 128, 3) and frame.dtype == np.uint8
    assert frame[36:, 64:].max() == 0 and frame[:36, :64].max() > 0  # three views, the fourth tile empty
    env.close()


def test_evaluate_team_scores_each_observer_and_writes_json_and_figures(tmp_path, capsys):
    import json

    from cuav_cli.main import main

    js = tmp_path / "team.json"
    assert main(["evaluate", "team", "--targets", "phantom", "mavic:attached", "--scenarios", "chase", "hover",
                 "--episodes", "1", "--seconds", "3", "--json", str(js), "--out", str(tmp_path / "fig")]) == 0
    result = json.loads(js.read_text())
    assert result["config"]["targets"] == ["phantom", "mavic"] and result["config"]["steps_per_episode"] == 90
    assert len(result["episodes"]) == 4  # two scenarios x one episode x two observers
    assert {(e["scenario"], e["observer"], e["target"]) for e in result["episodes"]} == {
        (s, k, m) for s in ("chase", "hover") for k, m in ((0, "phantom"), (1, "mavic"))}
    assert result["by_observer"]["1"]["episodes"] == 2 and result["overall"]["in_view_fraction"]["n"] == 4
    assert result["command"].startswith("cuav evaluate team")
    assert (tmp_path / "fig" / "team_chase.png").stat().st_size > 10_000
    assert (tmp_path / "fig" / "team_hover.png").is_file()
    assert "observer_1" in capsys.readouterr().out
    assert main(["evaluate", "team", "--targets", "phantom", "dji", "--json", str(js)]) == 2
    assert "targets[1].model: 'dji' is not allowed" in capsys.readouterr().err
    assert main(["evaluate", "team", "--targets", "phantom", "fpv:", "--json", str(js)]) == 2
    assert "--targets[1]: 'fpv:' is not allowed; expected MODEL or MODEL:PAYLOAD" in capsys.readouterr().err
    with pytest.raises(SystemExit):  # the single target's flags are not offered: the targets are --targets
        main(["evaluate", "team", "--target", "fpv", "--json", str(js)])


@pytest.mark.parametrize(("perception", "extra"), [
    ("oracle", {}), ("surrogate", {}), ("classical", {"other_targets": ["mavic"]}),
    ("surrogate", {"other_targets": ["mavic"], "keep_clear_m": 10.0}),
    ("classical", {"other_targets": ["mavic"], "ground_camera": "default", "scenario": "radar_cue"})])
def test_a_team_of_one_is_the_single_observer_env_step_for_step(perception, extra):
    """The team env runs one observer through the same functions, draws and order as PursuitEnv."""
    from cuav_env.envs.pursuit import PursuitEnv

    options = {"perception": perception, "scenario": "evasive", **extra}
    single, team = PursuitEnv(**options), TeamPursuitEnv(targets=["phantom"], env=options)
    chase = PurePursuit()
    obs, _ = single.reset(seed=5)
    team_obs, _ = team.reset(seed=5)
    np.testing.assert_array_equal(team_obs["observer_0"], obs)
    for _ in range(120):
        act = chase(obs)
        obs, reward, _, _, info = single.step(act)
        team_obs, rewards, _, _, infos = team.step({"observer_0": act})
        np.testing.assert_array_equal(team_obs["observer_0"], obs)
        assert rewards["observer_0"] == reward
        if "ground_camera" in extra:  # the team's info also names the pair its head follows, and if it turned
            ground = dict(infos["observer_0"]["ground_camera"])
            assert ground.pop("follows") == "observer_0" and ground.pop("pointing") == info["estimate"]["has_track"]
            assert ground == info["ground_camera"]
    assert infos["observer_0"]["truth"] == info["truth"] and infos["observer_0"]["estimate"] == info["estimate"]
    if "ground_camera" in extra:  # its frames reached the pipeline and were the same draws
        assert info["ground_camera"]["frame"]["in_view"] and single.estimator.last_inputs.ground is not None
    single.close()
    team.close()


def test_every_observer_reads_the_one_radars_scans_with_its_own_truth_ids():
    """radar_cue: both targets in the radar's beam; at each scan both pipelines get the same detections (same
    noise, misses and false alarms), the target of one being the other's intruder."""
    from cuav_env.estimation import OTHER_TARGET_ID0

    env = TeamPursuitEnv(targets=["phantom", "phantom"], env={"perception": "classical", "scenario": "radar_cue"})
    env.reset(seed=3)
    scans = 0
    for _ in range(60):
        env.step(dict.fromkeys(env.agents, HOVER))
        a, b = (seat.estimator.last_inputs.radar for seat in env.seats)
        assert (a is None) == (b is None)
        if a is None:
            continue
        scans += 1
        assert a[0] == b[0] and len(a[1]) == len(b[1])
        swap = {TARGET_ID: OTHER_TARGET_ID0, OTHER_TARGET_ID0: TARGET_ID, -1: -1}
        for da, db in zip(a[1], b[1], strict=True):
            np.testing.assert_array_equal(da.z, db.z)
            assert db.truth_id == swap[da.truth_id]
    assert scans >= 2
    assert any(m.truth_id == TARGET_ID for m in a[1])
    env.close()


def test_a_policy_trained_on_the_single_env_flies_every_observer(tmp_path):
    import json

    from cuav_cli.main import main

    policy = tmp_path / "p.zip"
    assert main(["train", "policy", "--out", str(policy), "--timesteps", "64", "--episode-seconds", "1",
                 "--scenario", "hover"]) == 0
    js = tmp_path / "team.json"
    assert main(["evaluate", "team", "--policy", str(policy), "--targets", "phantom", "fpv", "--scenarios", "hover",
                 "--episodes", "1", "--seconds", "1", "--json", str(js), "--out", str(tmp_path / "fig")]) == 0
    result = json.loads(js.read_text())
    assert result["policy"] == str(policy) and [e["target"] for e in result["episodes"]] == ["phantom", "fpv"]
    assert all(e["planned_steps"] == 30 for e in result["episodes"])


def test_a_team_of_one_on_a_drawn_path_is_the_single_observer_env(tmp_path):
    from cuav_env.envs.pursuit import PursuitEnv

    plan = str(write_flight_plan(tmp_path / "plan.txt", {1: np.array([[0.0, 0.0, 30.0], [80.0, 20.0, 30.0]])}))
    target = {"flight_plan": plan}
    single = PursuitEnv(perception="surrogate", target=target)
    team = TeamPursuitEnv(targets=[target], env={"perception": "surrogate"})
    chase = PurePursuit()
    obs, _ = single.reset(seed=2)
    team_obs, _ = team.reset(seed=2)
    for _ in range(60):
        np.testing.assert_array_equal(team_obs["observer_0"], obs)
        act = chase(obs)
        obs, *_ = single.step(act)
        team_obs, *_ = team.step({"observer_0": act})
    single.close()
    team.close()


def test_intruders_start_clear_of_the_starts_they_are_given():
    """place_intruders' also_taken: the other pairs' starts are avoided like the observer's and the target's."""
    from cuav_env.envs.intruders import place_intruders
    from cuav_env.scenarios.presets import ScenarioPreset

    env = TeamPursuitEnv(targets=["phantom"], env={"other_targets": ["fpv"]})
    env.reset(seed=0)
    preset = ScenarioPreset("arc", "hover", (30.0, 30.0), (-90.0, 90.0), (30.0, 30.0))  # a half circle of 30 m
    taken = np.array([30.0, 0.0, 30.0])  # its middle
    observer, target = np.array([0.0, 0.0, 30.0]), np.array([0.0, -200.0, 30.0])
    for seed in range(10):
        place_intruders(env.team.intruders, preset, np.random.default_rng(seed), observer, 0.0, target,
                        env.world.lift, env.world.clearance, also_taken=[taken])
        start = np.asarray(env.team.intruders[0].drone.read_state().position)
        assert np.linalg.norm(start - taken) >= MIN_SEPARATION_M
    env.close()


def test_the_video_shows_every_observer_and_changes_no_figure(tmp_path):
    from policies.team_evaluate import evaluate_team

    options = {"targets": ["phantom", "mavic"], "env": {"perception": "surrogate", "render_size": [160, 90]}}
    plain = evaluate_team(lambda a: PurePursuit(), options, episodes=1, seconds=1.0, progress=False)
    filmed = evaluate_team(lambda a: PurePursuit(), options, episodes=1, seconds=1.0, progress=False,
                           video_dir=tmp_path)
    assert filmed["episodes"] == plain["episodes"]
    import imageio.v3 as iio

    frames = iio.imread(tmp_path / "team_chase.mp4")
    assert frames.shape == (31, 96, 320, 3)  # the reset and 30 steps; two 160 x 90 views side by side (padded to 8)
    assert frames[:, :, :160].max() > 0 and frames[:, :, 160:].max() > 0


def test_collision_episodes_count_observers_flying_into_observers(monkeypatch):
    import policies.team_evaluate as te

    crashes = iter([[None, None], ["target_0", None], ["observer_1", "observer_0"]])  # episode by episode

    def fake_episode(env, policies, seed, steps, video=None):
        records = [{"observer": k, "collided_with": c, "crashed": float(c is not None)}
                   for k, c in enumerate(next(crashes))]
        return records, {}

    monkeypatch.setattr(te, "run_team_episode", fake_episode)
    result = te.evaluate_team(lambda a: PurePursuit(), {"targets": ["phantom", "phantom"]}, episodes=3,
                              seconds=1.0, progress=False)
    assert result["collision_episodes"] == 1  # the observer flying into its target is a crash, not this
    assert [e["collided_with"] for e in result["episodes"]] == [None, None, "target_0", None, "observer_1",
                                                                "observer_0"]


def test_the_team_evaluation_reports_how_far_off_each_observers_designation_was(tmp_path):
    import json

    from cuav_cli.main import main

    js = tmp_path / "team.json"
    run = ["evaluate", "team", "--perception", "surrogate", "--episodes", "2", "--seconds", "1", "--json", str(js),
           "--out", str(tmp_path / "figs")]
    assert main([*run, "--designation-std", "6", "0.5"]) == 0
    result = json.loads(js.read_text())
    assert result["config"]["team_options"]["env"]["designation_std"] == [6.0, 0.5]
    errors = [e["designation_error_m"] for e in result["episodes"]]
    assert len(errors) == 4 and len(set(errors)) == 4 and all(0.0 < e < 40.0 for e in errors)
    assert main(run) == 0  # exact: nothing to report
    assert all("designation_error_m" not in e for e in json.loads(js.read_text())["episodes"])


def test_each_observers_designation_error_is_the_same_whatever_the_link():
    drawn = []
    for link in ("ideal", "degraded"):
        env = TeamPursuitEnv(targets=["phantom", "mavic"], share_detections=True, datalink=link,
                             env={"perception": "surrogate", "designation_std": [5.0, 1.0]})
        try:
            env.reset(seed=3)
            drawn.append([seat.estimator.designation[0] - np.asarray(env.truth(a).target.position)
                          for seat, a in zip(env.seats, env.possible_agents, strict=True)])
        finally:
            env.close()
    for ideal, degraded in zip(*drawn, strict=True):
        assert np.linalg.norm(ideal) > 0.0 and np.array_equal(ideal, degraded)
    assert not np.array_equal(drawn[0][0], drawn[0][1])  # each observer draws its own
