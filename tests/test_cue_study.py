"""The ground-camera cue study (cuav_env/evaluation/cue.py, scripts/ground_camera_cue.py) on one short pair."""

from __future__ import annotations

import json

import pytest

from cuav_env.evaluation.cue import CueCase, cases, evaluate_cue
from cuav_env.evaluation.cue_plots import plot_cue_study
from perception.validation import ConfigError
from tests.script_module import load_script


def test_cases_cover_every_combination_and_cross_weather_with_world():
    worlds, weathers = ["flat", "blocks", "landscape", "citypark"], ["sunny", "rainy", "snowy", "foggy"]
    todo = cases(["phantom", "fpv"], ["none", "hanging"], worlds, weathers, 1, 100)
    assert len(todo) == 16 and len({c.seed for c in todo}) == 16
    assert {(c.model, c.payload, c.world) for c in todo} == {
        (m, p, w) for m in ("phantom", "fpv") for p in ("none", "hanging") for w in worlds}
    assert {(c.world, c.weather) for c in todo} == {(w, x) for w in worlds for x in weathers}  # a Latin square
    assert len(cases(["phantom"], ["none"], ["flat"], weathers, 3, 0)) == 3


def test_one_pair_scores_both_arms_and_the_camera_sharpens_the_cue(tmp_path):
    result = evaluate_cue([CueCase("phantom", "hanging", "flat", "sunny", 9100)], perception="learned",
                          seconds=2.5, settle_s=1.0, progress=False)
    alone, cam = result["episodes"]
    assert alone["ground_camera"] is None and cam["ground_camera"] == "default"
    assert alone["observer_saw_target_steps"] == 0 and cam["observer_saw_target_steps"] == 0  # it faces away
    assert alone["ground_frames"] == 0 and cam["ground_frames"] == 25
    assert cam["ground_detected_fraction"] > 0.3 and 8 < cam["ground_box_width_px"] < 30
    assert cam["vertical_rmse_m"] < 0.5 * alone["vertical_rmse_m"]
    assert alone["final_payload_prob"] == 0.5 and alone["payload_decision_s"] is None  # nothing saw pixels
    assert cam["payload_decision_s"] is not None and cam["payload_decision_right"] == 1.0
    s = result["summary"]
    assert set(s) == {"radar_only", "ground_camera_default"}
    assert s["ground_camera_default"]["by_world"]["flat"]["payload_decision_right"]["mean"] == 1.0
    plot_cue_study(result, tmp_path / "cue.png")
    assert (tmp_path / "cue.png").stat().st_size > 10_000
    json.dumps(result)  # plain data


def test_bad_settings_name_the_field():
    with pytest.raises(ConfigError, match="cases"):
        evaluate_cue([], progress=False)
    with pytest.raises(ConfigError, match="settle_s"):
        evaluate_cue([CueCase("phantom", "none", "flat", "sunny", 1)], seconds=2.0, settle_s=3.0, progress=False)
    script = load_script("ground_camera_cue")
    with pytest.raises(SystemExit):
        script.main(["--episodes", "0"])
