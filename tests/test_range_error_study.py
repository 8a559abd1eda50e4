"""scripts/range_error_study.py: closed-loop episodes under four bookings of the learned range's error."""

from __future__ import annotations

import json

import pytest

from tests.script_module import load_script


def test_each_booking_builds_the_pipeline_it_names():
    study = load_script("range_error_study")
    expected = {"white": (0.0, 3.0, None), "white_priority_1": (0.0, 1.0, None),
                "correlated": (0.47, 3.0, 1.37), "correlated_priority_1": (0.47, 1.0, 1.37)}
    assert set(expected) == set(study.VARIANTS)
    for variant, (share, priority, tau) in expected.items():
        env = study.make_env("chase", variant)
        per = env.estimator.perception
        assert per.config.range_correlated_share == pytest.approx(share, abs=0.01)
        assert per.config.radar_range_priority == priority
        kalman = per.tracks.config.kalman
        assert (kalman.correlation_time_s is None) if tau is None else kalman.correlation_time_s == pytest.approx(tau,
                                                                                                                   abs=0.01)
        assert per.distance is not None and env.estimator.perception_config is per.config
        env.close()
    with pytest.raises(ValueError, match="variant: 'pink'"):
        study.make_env("chase", "pink")


def test_the_study_writes_its_table(tmp_path, capsys):
    study = load_script("range_error_study")
    assert study.main(["--out", str(tmp_path), "--episodes", "1", "--seconds", "2", "--scenarios", "chase",
                       "--variants", "white", "correlated"]) == 0
    written = json.loads((tmp_path / "range_error_study.json").read_text())
    assert set(written["results"]) == {"white", "correlated"}
    chase = written["results"]["correlated"]["chase"]
    assert chase["position_rmse_m"]["n"] == 1 and chase["position_rmse_m"]["mean"] > 0
    assert written["results"]["white"]["all"]["position_rmse_m"]["n"] == 1
    assert written["config"]["bookings"]["correlated"] == {"range_error": "correlated"}
    assert (tmp_path / "range_error_study.png").stat().st_size > 10_000
    assert "correlated" in capsys.readouterr().out
    assert study.main(["--out", str(tmp_path), "--variants", "pink"]) == 2
    assert "variants: 'pink' is not allowed" in capsys.readouterr().err
