"""scripts/covariance_check.py: the belief's NEES under each covariance, from seeded closed-loop episodes."""

from __future__ import annotations

import json

import numpy as np

from tests.script_module import load_script


def test_the_check_scores_each_covariance_and_the_world_one_is_never_the_surer(tmp_path, capsys):
    check = load_script("covariance_check")
    result, values = check.run(["chase"], episodes=1, seconds=3.0, seed=1000, navigation="consumer",
                               perception="surrogate", progress=False)
    chase = values["chase"]
    assert set(chase) == set(check.SCORES) and len(chase["world"]) > 40
    assert all(len(v) == len(chase["world"]) for v in chase.values())
    # the env reports the track's covariance with the own-position error added: never a larger NEES
    world, track = np.asarray(chase["world"]), np.asarray(chase["track_only"])
    assert np.all(world <= track + 1e-9) and np.median(world) < 0.8 * np.median(track)
    # the consumer receiver's bias walk only adds to what the own filter believes
    assert np.all(np.asarray(chase["own_actual"]) <= np.asarray(chase["own_filter"]) + 1e-9)
    assert result["overall"]["world"]["steps"] == len(chase["world"])
    assert 0.0 <= result["by_scenario"]["chase"]["relative"]["within_95"] <= 1.0

    assert check.main(["--out", str(tmp_path), "--episodes", "1", "--seconds", "2", "--scenarios", "hover"]) == 0
    written = json.loads((tmp_path / "covariance_check.json").read_text())
    assert written["config"]["navigation"] == "consumer" and written["consistent"]["within_95"] == 0.95
    assert (tmp_path / "covariance_check.png").stat().st_size > 10_000
    assert "world" in capsys.readouterr().out


def test_bad_options_name_the_field(tmp_path, capsys):
    check = load_script("covariance_check")
    assert check.main(["--out", str(tmp_path), "--navigation", "gps"]) == 2
    assert "navigation" in capsys.readouterr().err
    assert check.main(["--out", str(tmp_path), "--perception", "oracle"]) == 2
    assert "perception: 'oracle' is not allowed" in capsys.readouterr().err
    assert check.main(["--out", str(tmp_path), "--episodes", "0"]) == 2
    assert "episodes" in capsys.readouterr().err
    assert check.main(["--out", str(tmp_path), "--range-error", "pink"]) == 2
    assert "range_error" in capsys.readouterr().err


def test_the_check_runs_with_the_consider_state(tmp_path):
    check = load_script("covariance_check")
    assert check.main(["--out", str(tmp_path), "--episodes", "1", "--seconds", "2", "--scenarios", "chase",
                       "--range-error", "correlated"]) == 0
    written = json.loads((tmp_path / "covariance_check.json").read_text())
    assert written["config"]["range_error"] == "correlated" and written["overall"]["world"]["steps"] > 20
