"""flight_plan.txt (SPEC §6): reading the published format, writing it back, and a target flying it."""

from __future__ import annotations

import numpy as np
import pytest

from cuav_env.config import load_env_config
from cuav_env.envs.pursuit import PursuitEnv
from cuav_env.scenarios.behaviours import MIN_ALTITUDE, FollowPath
from cuav_env.scenarios.flight_plan import altitude_ramp, read_flight_plan, resample, write_flight_plan
from perception.validation import ConfigError

SPEC_EXAMPLE = """Curve ID: 1
X: 200.99009900990097, Y: 57.92079207920793, Z: -1.0
X: 200.0, Y: 58.415841584158414, Z: -1.0416666666666667
Curve ID: 2
X: 198.5148514851485, Y: -54.45544554455446, Z: -22.0
"""


def test_the_published_example_reads_into_the_world_frame(tmp_path):
    path = tmp_path / "flight_plan.txt"
    path.write_text(SPEC_EXAMPLE)
    plan = read_flight_plan(path)
    assert sorted(plan.curves) == [1, 2]
    # X north, Y east, Z down -> x east, y north, z up
    np.testing.assert_allclose(plan.curve(1)[0], [57.92079207920793, 200.99009900990097, 1.0])
    np.testing.assert_allclose(plan.curve(1)[1], [58.415841584158414, 200.0, 1.0416666666666667])
    np.testing.assert_allclose(plan.curve(2), [[-54.45544554455446, 198.5148514851485, 22.0]])


def test_writing_resamples_every_curve_to_one_count_and_reads_back(tmp_path):
    a = np.array([[0.0, 0.0, 30.0], [100.0, 0.0, 30.0]])
    b = np.array([[0.0, 0.0, 10.0], [0.0, 30.0, 10.0], [0.0, 30.0, 40.0]])
    path = write_flight_plan(tmp_path / "plan.txt", {1: a, 7: b}, points=11)
    text = path.read_text().splitlines()
    assert text[0] == "Curve ID: 1" and text[1] == "X: 0.0, Y: 0.0, Z: -30.0" and text[12] == "Curve ID: 7"
    plan = read_flight_plan(path)
    assert {k: len(v) for k, v in plan.curves.items()} == {1: 11, 7: 11}
    np.testing.assert_allclose(plan.curve(1)[:, 0], np.linspace(0.0, 100.0, 11))
    np.testing.assert_allclose(plan.curve(7)[[0, -1]], b[[0, -1]])
    steps = np.linalg.norm(np.diff(plan.curve(7), axis=0), axis=1)
    np.testing.assert_allclose(steps, 6.0)  # 60 m of path in ten equal steps, round the corner
    assert len(read_flight_plan(write_flight_plan(tmp_path / "p2.txt", {1: a, 2: b})).curve(1)) == 3


def test_a_curve_with_the_count_asked_is_written_as_it_is_and_a_bom_is_read(tmp_path):
    corner = np.array([[0.0, 0.0, 30.0], [10.0, 0.0, 30.0], [10.0, 90.0, 30.0]])  # unequal legs
    back = read_flight_plan(write_flight_plan(tmp_path / "plan.txt", {1: corner}))
    np.testing.assert_allclose(back.curve(1), corner)  # the corner is kept
    bom = tmp_path / "bom.txt"
    bom.write_bytes(b"\xef\xbb\xbf" + SPEC_EXAMPLE.encode())  # saved by a Windows editor
    assert sorted(read_flight_plan(bom).curves) == [1, 2]
    for bad in ({"points": 0}, {"points": True}):
        with pytest.raises(ConfigError, match="points"):
            write_flight_plan(tmp_path / "p.txt", {1: corner}, **bad)
    with pytest.raises(ConfigError, match="its folder does not exist"):
        write_flight_plan(tmp_path / "missing" / "p.txt", {1: corner})
    with pytest.raises(ConfigError, match="ids are non-negative"):
        write_flight_plan(tmp_path / "p.txt", {-2: corner})


def test_resample_and_the_editors_altitude_ramp():
    np.testing.assert_allclose(resample(np.array([[0.0, 0, 0], [0, 0, 0]]), 3), np.zeros((3, 3)))
    np.testing.assert_allclose(resample(np.array([[1.0, 2, 3]]), 2), [[1, 2, 3], [1, 2, 3]])
    np.testing.assert_allclose(altitude_ramp(10.0, 40.0, 4), [10.0, 20.0, 30.0, 40.0])
    np.testing.assert_allclose(altitude_ramp(5.0, 9.0, 1), [5.0])
    with pytest.raises(ConfigError, match="^n: "):
        altitude_ramp(5.0, 9.0, 0)


@pytest.mark.parametrize("text, message", [
    ("X: 1, Y: 2, Z: 3\n", "line 1: a point before the first"),
    ("Curve ID: 1\nX: 1, Y: 2\n", "line 2: 'X: 1, Y: 2' is neither"),
    ("Curve ID: 1\nX: 1, Y: 2, Z: 1e999\n", "line 2: 'X: 1, Y: 2, Z: 1e999' is not finite"),
    ("Curve ID: 1\nX: 1, Y: 2, Z: nan\n", "has a value that is not a plain decimal number"),
    ("Curve ID: 1\nX: 1, Y: two, Z: 3\n", "line 2: 'X: 1, Y: two, Z: 3' has a value that is not a plain"),
    ("Curve ID: 1\nX: 1_000, Y: 2, Z: 3\n", "has a value that is not a plain decimal number"),
    ("Curve ID: one\n", "line 1: curve id 'one' is not a non-negative integer"),
    ("Curve ID: -1\n", "line 1: curve id '-1' is not a non-negative integer"),
    ("Curve ID: 1\nX: 1, Y: 2, Z: 3\n\nCurve ID: 1\n", "line 4: curve id 1 appears twice"),
    ("Curve ID: 1\nCurve ID: 2\nX: 1, Y: 2, Z: 3\n", "curve(s) [1] have no points"),
    ("\n\n", "holds no 'Curve ID: N' block"),
])
def test_bad_files_are_named_with_their_line(tmp_path, text, message):
    path = tmp_path / "plan.txt"
    path.write_text(text)
    with pytest.raises(ConfigError, match="^flight_plan: ") as err:
        read_flight_plan(path)
    assert message in str(err.value)


def test_the_env_options_are_checked_when_the_env_is_made(tmp_path):
    path = write_flight_plan(tmp_path / "plan.txt", {3: np.array([[0.0, 0.0, 20.0], [10.0, 0.0, 20.0]])})
    with pytest.raises(ConfigError) as err:
        load_env_config(None, target={"flight_plan": str(tmp_path / "missing.txt")})
    assert err.value.field == "target.flight_plan"
    with pytest.raises(ConfigError, match=r"its curves: \[3\]") as err:
        load_env_config(None, target={"flight_plan": str(path)})  # curve 1 by default
    assert err.value.field == "target.flight_plan_curve"
    config = load_env_config(None, target={"flight_plan": str(path), "flight_plan_curve": 3})
    assert config.target.flight_plan_curve == 3


def test_a_target_flies_its_drawn_path_from_its_first_point(tmp_path):
    leg = np.column_stack([np.linspace(30.0, 70.0, 41), np.zeros(41), np.full(41, 25.0)])
    up = np.column_stack([np.full(20, 70.0), np.linspace(1.0, 20.0, 20), np.full(20, 25.0)])
    path = write_flight_plan(tmp_path / "plan.txt", {1: np.concatenate([leg, up])})
    env = PursuitEnv(scenario="chase", target={"flight_plan": str(path), "speed": 8.0})
    try:
        assert isinstance(env.behaviour, FollowPath)
        _, info = env.reset(seed=0)
        np.testing.assert_allclose(info["truth"]["target_position"], [30.0, 0.0, 25.0], atol=0.05)
        np.testing.assert_allclose(info["truth"]["observer_position"][:2], [0.0, 0.0], atol=0.05)
        assert info["truth"]["in_view"]  # the observer starts facing the path's start
        track = []
        for _ in range(330):  # 11 s: 60 m of path at up to 8 m/s, then hold
            _, _, terminated, _, info = env.step(np.zeros(4, dtype=np.float32))
            track.append(info["truth"]["target_position"])
            assert not terminated
        track = np.array(track)
        assert env.behaviour.finished
        np.testing.assert_allclose(track[-1], [70.0, 20.0, 25.0], atol=1.0)
        on_leg = track[track[:, 0] < 55.0]  # before the corner (cut by the ~11 m look-ahead): on the line
        assert np.abs(on_leg[:, 1]).max() < 0.5 and np.abs(on_leg[:, 2] - 25.0).max() < 1.0
        assert np.linalg.norm(track[90] - track[60]) / 1.0 > 6.0  # flies near its speed along the leg
    finally:
        env.close()


def test_points_below_the_floor_are_raised():
    flat = FollowPath(np.array([[0.0, 0.0, -3.0], [5.0, 0.0, 12.0]]), speed=5.0)
    np.testing.assert_allclose(flat.points[:, 2], [MIN_ALTITUDE, 12.0])
    hilly = FollowPath(np.array([[0.0, 0.0, 10.0]]), speed=5.0, clearance=lambda x, y: 20.0)
    assert hilly.points[0, 2] == 20.0 + MIN_ALTITUDE


def test_over_terrain_the_path_keeps_its_heights_and_a_path_from_the_origin_is_flown(tmp_path):
    from cuav_env.scenarios.presets import PATH_OBSERVER_BEHIND_M

    path = write_flight_plan(tmp_path / "plan.txt", {1: np.array([[0.0, 0.0, 90.0], [0.0, 60.0, 90.0]])})
    env = PursuitEnv(world="landscape", target={"flight_plan": str(path)})
    try:
        _, info = env.reset(seed=0)
        ground = env.world.clearance(0.0, 0.0)
        wanted = max(90.0, ground + MIN_ALTITUDE)
        np.testing.assert_allclose(info["truth"]["target_position"], [0.0, 0.0, wanted], atol=0.05)  # not lifted
        obs = np.asarray(info["truth"]["observer_position"])
        np.testing.assert_allclose(obs[:2], [0.0, -PATH_OBSERVER_BEHIND_M], atol=0.05)  # behind, not on it
        assert obs[2] >= env.world.clearance(*obs[:2]) + MIN_ALTITUDE - 0.05
        for _ in range(30):
            _, _, terminated, _, info = env.step(np.zeros(4, dtype=np.float32))
            assert not terminated, info.get("crash")
        assert abs(info["truth"]["target_position"][2] - wanted) < 1.5
    finally:
        env.close()


def test_relative_paths_in_a_yaml_file_are_its_folders(tmp_path, monkeypatch):
    folder = tmp_path / "scenario"
    folder.mkdir()
    write_flight_plan(folder / "plan.txt", {1: np.array([[0.0, 0.0, 20.0], [10.0, 0.0, 20.0]])})
    (folder / "env.yaml").write_text("target:\n  flight_plan: plan.txt\n")
    monkeypatch.chdir(tmp_path)  # not the YAML's folder
    config = load_env_config(folder / "env.yaml")
    assert config.target.flight_plan == str(folder / "plan.txt")
    with pytest.raises(ConfigError, match="without a flight_plan") as err:
        load_env_config(None, target={"flight_plan_curve": 2})
    assert err.value.field == "target.flight_plan_curve"


def test_the_demo_and_the_policy_evaluation_fly_a_plan_from_the_command_line(tmp_path, capsys):
    import csv
    import json

    from cuav_cli.main import main

    plan = write_flight_plan(tmp_path / "plan.txt", {4: np.array([[40.0, 10.0, 28.0], [80.0, 10.0, 28.0]])})
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "--perception", "oracle", "--world", "flat", "--no-video", "--seconds",
                 "1", "--flight-plan", str(plan), "--flight-plan-curve", "4"]) == 0
    with open(out / "episode.csv") as fh:
        first = next(csv.DictReader(fh))
    assert abs(float(first["tgt_x"]) - 40.0) < 0.5 and abs(float(first["tgt_y"]) - 10.0) < 0.5
    assert json.loads((out / "metrics.json").read_text())["flight_plan"] == {"file": str(plan), "curve": 4}
    js = tmp_path / "eval.json"
    assert main(["evaluate", "policy", "--policy", "pure_pursuit", "--scenarios", "hover", "--episodes", "1",
                 "--seconds", "1", "--flight-plan", str(plan), "--flight-plan-curve", "4", "--json", str(js),
                 "--out", str(tmp_path / "figs")]) == 0
    (episode,) = json.loads(js.read_text())["episodes"]
    assert episode["start_range_m"] == pytest.approx(30.0, abs=0.5)  # the observer 30 m behind the path start
    assert main(["demo", "--out", str(out), "--no-video", "--seconds", "1", "--flight-plan-curve", "4"]) == 2
    assert "target.flight_plan_curve: 4 given without a flight_plan" in capsys.readouterr().err
