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


def test_resample_and_the_editors_altitude_ramp():
    np.testing.assert_allclose(resample(np.array([[0.0, 0, 0], [0, 0, 0]]), 3), np.zeros((3, 3)))
    np.testing.assert_allclose(resample(np.array([[1.0, 2, 3]]), 2), [[1, 2, 3], [1, 2, 3]])
    np.testing.assert_allclose(altitude_ramp(10.0, 40.0, 4), [10.0, 20.0, 30.0, 40.0])
    np.testing.assert_allclose(altitude_ramp(5.0, 9.0, 1), [5.0])


@pytest.mark.parametrize("text, message", [
    ("X: 1, Y: 2, Z: 3\n", "line 1: a point before the first"),
    ("Curve ID: 1\nX: 1, Y: 2\n", "line 2: 'X: 1, Y: 2' is neither"),
    ("Curve ID: 1\nX: 1, Y: 2, Z: nan\n", "line 2: 'X: 1, Y: 2, Z: nan' is not finite"),
    ("Curve ID: 1\nX: 1, Y: two, Z: 3\n", "line 2: 'X: 1, Y: two, Z: 3' has a value that is not a number"),
    ("Curve ID: one\n", "line 1: curve id 'one' is not an integer"),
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
