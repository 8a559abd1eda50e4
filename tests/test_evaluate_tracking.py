"""``cuav evaluate tracking`` on short patterns: keys, figures, CLI; the flight-test behaviours."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from cuav_cli.main import main
from cuav_env.evaluation.tracking import evaluate_tracking, run_episode, write_figures
from cuav_env.scenarios.behaviours import OffsetHolds, TurnInPlace, make_behaviour


def test_short_evaluation_has_the_keys_and_writes_figures(tmp_path):
    result, records = evaluate_tracking(episodes=1, patterns=("approach_retreat", "turn_in_place"), seconds=4.0,
                                        compare_navigation=("ideal",), progress=False)
    assert result["distance_model"] == "learned"
    for key in ("azimuth_rmse_deg", "elevation_rmse_deg", "range_rmse_m", "position_rmse_m", "by_hover_distance",
                "by_navigation", "targets", "env_steps_per_s"):
        assert key in result
    assert set(result["range_rmse_m"]) == {"raw", "tracked"}
    assert {"raw", "tracked", "camera_only", "radar_only", "fused"} <= set(result["position_rmse_m"])
    assert set(result["by_navigation"]) == {"consumer", "ideal"}
    assert all(math.isfinite(result[k]) for k in ("azimuth_rmse_deg", "elevation_rmse_deg"))
    assert result["position_rmse_m"]["tracked"] < result["position_rmse_m"]["raw"]
    # the range alone: with exact own navigation the track smooths the camera's range; under consumer
    # navigation a 4 s track (fused with the ground radar in world coordinates) also carries the
    # observer's GNSS error, which a single camera range, measured in the camera frame, does not
    ideal = result["by_navigation"]["ideal"]
    assert ideal["range_rmse_m"]["tracked"] < ideal["range_rmse_m"]["raw"]
    first = result["by_hover_distance"][0]
    assert first["distance_m"] == 20.0 and first["range_raw"]["n"] > 30
    assert set(first["range_raw"]) == {"mean_error", "std", "rmse", "n"}
    # every pipeline's belief is scored against its world covariance over its confirmed steps
    nees = result["position_nees"]
    assert {"fused", "camera_only", "radar_only"} <= set(nees)
    fused = records["consumer"][0]
    tracked = np.all(np.isfinite(fused.est["fused"]), axis=1)
    assert np.isfinite(fused.nees["fused"][tracked]).all() and np.isnan(fused.nees["fused"][~tracked]).all()
    assert nees["fused"]["steps"] == result["summary"]["tracked"]["n"] and 0 < nees["fused"]["median"]
    assert result["by_navigation"]["ideal"]["position_nees"]["steps"] > 0
    json.dumps(result)  # plain data
    files = write_figures(result, records["consumer"], tmp_path)
    assert set(files) == {"tracking_time_series.png", "error_vs_distance.png", "camera_radar_fused.png"}
    assert all((tmp_path / f).stat().st_size > 10_000 for f in files)


def _raw_range_rmse(rec) -> float:
    err = np.linalg.norm(rec.raw_rel, axis=1) - np.linalg.norm(rec.raw_target - rec.raw_observer, axis=1)
    return float(np.sqrt(np.mean(err ** 2)))


def test_learned_range_beats_the_classical_range_on_the_same_episode():
    learned = run_episode("approach_retreat", 0, "ideal", seconds=4.0, distance="learned")
    classical = run_episode("approach_retreat", 0, "ideal", seconds=4.0, distance="classical")
    assert len(learned.raw) > 30 and len(classical.raw) > 30
    # the phantom is not the 0.5 m the focal-length method assumes; the regressor knows its look
    assert _raw_range_rmse(learned) < 0.75 * _raw_range_rmse(classical)
    with pytest.raises(ValueError, match="distance: 'radar'"):
        run_episode("approach_retreat", 0, distance="radar")
    with pytest.raises(ValueError, match="distance"):
        evaluate_tracking(distance="lidar", progress=False)


def test_cli_writes_json(tmp_path, capsys):
    out = tmp_path / "eval.json"
    assert main(["evaluate", "tracking", "--json", str(out), "--out", str(tmp_path / "figs"), "--patterns",
                 "left_right", "--seconds", "3", "--episodes", "1", "--no-compare", "--distance", "classical",
                 "--motion", "cv", "--accel-std", "5"]) == 0
    data = json.loads(out.read_text())
    assert data["patterns"] == ["left_right"] and data["navigation"] == "consumer"
    assert data["distance_model"] == "classical"
    assert data["perception_overrides"] == {"motion": "cv", "accel_std": 5.0}
    assert "azimuth RMSE" in capsys.readouterr().out
    assert main(["evaluate", "tracking", "--json", str(out), "--seconds", "1", "--accel-std", "-1"]) == 2
    assert "--accel-std: -1.0 is not allowed" in capsys.readouterr().err
    assert main(["evaluate", "tracking", "--json", str(out), "--patterns", "spiral", "--seconds", "1"]) == 2


def test_flight_test_behaviours():
    rng = np.random.default_rng(0)
    start, obs = np.array([35.0, 0.0, 30.0]), np.array([0.0, 0.0, 30.0])
    b = make_behaviour("up_down", 6.0)
    assert isinstance(b, OffsetHolds)
    b.reset(rng, start.copy(), obs)
    np.testing.assert_allclose(b.goal(), [35.0, 0.0, 40.0])
    lr = make_behaviour("left_right", 6.0)
    lr.reset(rng, np.array([0.0, 35.0, 30.0]), obs)  # line of sight north: left is west
    np.testing.assert_allclose(lr.goal(), [-10.0, 35.0, 30.0], atol=1e-9)
    assert isinstance(make_behaviour("turn_in_place", 6.0), TurnInPlace)
    with pytest.raises(ValueError, match="turn_in_place"):
        make_behaviour("loop", 6.0)
    with pytest.raises(ValueError, match="policy"):
        run_episode("chase", 0)
    with pytest.raises(ValueError, match="pattern"):
        run_episode("spiral", 0)


def test_each_pattern_flies_its_own_behaviour_through_the_episodes_resets():
    # before: the env's reset put the scenario's approach/retreat back, so up/down and left/right
    # episodes flew towards and away from the observer instead
    up = np.asarray(run_episode("up_down", 0, "ideal", seconds=6.0, distance="classical").target)
    side = np.asarray(run_episode("left_right", 0, "ideal", seconds=6.0, distance="classical").target)
    assert np.ptp(up[:, 0]) < 0.5 and np.ptp(up[:, 2]) > 8.0  # holds its range, climbs towards +10 m
    assert np.ptp(side[:, 0]) < 0.5 and np.ptp(side[:, 1]) > 8.0 and np.ptp(side[:, 2]) < 0.5
