"""The `cuav` command: the demo writes its files; bad options give a clear message, no traceback."""

from __future__ import annotations

import json
import statistics
import subprocess
import sys

import imageio.v3 as iio
import numpy as np
import pytest

from cuav_cli.main import main


def test_demo_writes_video_plot_and_metrics(tmp_path):
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "--seconds", "2", "--target", "mavic", "--payload", "hanging"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["steps"] == 60 and metrics["target"] == "mavic" and metrics["payload"] == "hanging"
    assert 0.0 <= metrics["in_view_fraction"] <= 1.0 and metrics["range_m"]["min"] > 0
    frames = iio.imread(out / "onboard.mp4")
    assert frames.shape[0] == 60 and frames.shape[3] == 3 and frames.std() > 5
    png = iio.imread(out / "trajectory.png")
    assert png.shape[0] > 400 and png.shape[1] > 600
    rows = (out / "episode.csv").read_text().splitlines()
    assert rows[0].startswith("t,obs_x") and len(rows) == 61


def test_bad_option_is_reported_without_traceback(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "cuav_cli.main", "demo", "--out", str(tmp_path), "--target",
                           "phantom9", "--no-video"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert "target.model: 'phantom9' is not allowed" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_benchmark_pieces_measure_something():
    from cuav_env.benchmark import bare_loop, env_loop, step_response
    from cuav_env.envs.pursuit import PursuitEnv

    env = PursuitEnv()
    env.reset(seed=0)
    assert bare_loop(env, 20) > 0 and env_loop(env, 20, np.random.default_rng(0)) > 0
    env.close()
    q = step_response("observer", 120.0)
    assert q["t90_s"] < 1.5 and q["overshoot_pct"] < 20 and q["hover_drift_10s_m"] < 0.1


def test_evaluate_speed_writes_the_per_crop_times(tmp_path, capsys):
    out = tmp_path / "speed.json"
    assert main(["evaluate", "speed", "--json", str(out), "--rounds", "2", "--repeats", "5"]) == 0
    data = json.loads(out.read_text())
    assert data["threads"] == 1 and data["rounds"] == 2 and len(data["both_ms_per_crop_by_round"]) == 2
    assert 0 < data["distance_ms_per_crop"] < data["both_ms_per_crop"]
    assert data["both_ms_per_crop"] == pytest.approx(data["payload_ms_per_crop"] + data["distance_ms_per_crop"],
                                                    rel=0.5)  # medians of sums vs sums of medians
    assert data["parameters"]["payload"] > data["parameters"]["distance"] > 0
    for key in ("payload_ms_per_crop", "distance_ms_per_crop", "both_ms_per_crop", "payload_ms_per_crop_batch32"):
        assert data[f"{key}_eager"] > 0  # the eager modules, timed in the same run as the frozen graphs
    printed = capsys.readouterr().out
    assert "ms per crop" in printed and "against the eager modules" in printed
    from perception.learned import default_payload
    assert main(["evaluate", "speed", "--json", str(out), "--rounds", "2", "--repeats", "5",
                 "--baseline-payload", str(default_payload())]) == 0
    data = json.loads(out.read_text())
    assert data["baseline_payload_weights"] == str(default_payload()) and data["baseline_payload_ms_per_crop"] > 0
    assert len(data["payload_speedup_vs_baseline_by_round"]) == 2
    # the same classifier against itself: about 1, but a loaded machine can make one round of two 10x
    # off, so the test checks the reported figure is the median of the rounds' ratios, not its size
    rounds = data["payload_speedup_vs_baseline_by_round"]
    assert all(r > 0 for r in rounds)
    assert data["payload_speedup_vs_baseline"] == pytest.approx(statistics.median(rounds))
    assert "in the same rounds" in capsys.readouterr().out
    assert main(["evaluate", "speed", "--json", str(out), "--rounds", "0"]) == 2
    assert "rounds: 0 is not allowed" in capsys.readouterr().err


def test_evaluate_perception_summary_lines_round_and_name_what_is_missing():
    from cuav_cli.perception_eval_cmd import summary_lines

    result = {"payload": {"accuracy": 0.93712, "accuracy_ge12px": 0.96705, "accuracy_20_100m": None},
              "distance": {"rmse_m": 6.184, "rel_rmse_ge12px": 0.08498, "rel_rmse_lt12px": 0.09566,
                           "classical_rmse_m": 70.47, "baseline_rmse_m": 14.591, "n_cut_by_border_ge12px": 31,
                           "rel_rmse_ge12px_whole_box": 0.06584, "cut_share_of_sq_rel_error_ge12px": 0.407}}
    payload, distance = summary_lines(result)
    assert payload == "payload accuracy 0.937 (>= 12 px 0.967, 20-100 m n/a)"
    assert "relative RMSE >= 12 px 8.50 % (whole boxes 6.58 %; the 31 cut by the image border hold 41 %" in distance
    assert distance.endswith("< 12 px 9.57 %; classical 70.47 m; published CNN 14.59 m")
    del result["distance"]["baseline_rmse_m"]
    result["distance"]["n_cut_by_border_ge12px"] = 0
    _, distance = summary_lines(result)
    assert "whole boxes" not in distance and distance.endswith("published CNN not run (--baseline none)")
