"""scripts/generalisation.py: the leave-one-type-out protocol trains without the type and tests on it."""

from __future__ import annotations

import json

import pytest

from cuav_env.dataset.config import DatasetConfig
from cuav_env.dataset.generator import generate
from perception.checkpoints import load_distance, load_payload
from perception.data import load_crops
from tests.script_module import load_script

generalisation = load_script("generalisation")


def test_leave_one_type_out_trains_without_it_and_tests_on_it_only(tmp_path):
    data = tmp_path / "data"
    generate(DatasetConfig.from_dict({"frames": 60, "sequence_length": 2, "seed": 21, "models": ["fpv", "mavic"],
                                      "weathers": ["sunny"]}), data, progress=False)
    rows = load_crops(data).rows
    n_fpv = sum(r["model"] == "fpv" for r in rows)
    assert 0 < n_fpv < len(rows)
    out = tmp_path / "gen"
    argv = ["--train", str(data), "--test", str(data), "--out", str(out), "--epochs", "1",
            "--only", "loo_fpv", "--payload-classes", "3"]
    assert generalisation.main(argv) == 0
    result = json.loads((out / "loo_fpv.json").read_text())
    assert result["train_samples"] == len(rows) - n_fpv and result["test_samples"] == n_fpv
    assert "--payload-classes 3" in result["command"]
    assert 0.0 <= result["payload_accuracy"] <= 1.0 and result["distance_rmse_m"] > 0
    assert load_payload(out / "loo_fpv_payload.pt").cfg.num_classes == 3
    assert set(json.loads((out / "summary.json").read_text())) == {"loo_fpv"}
    # a finished experiment is read back, not retrained
    stamp = (out / "loo_fpv_payload.pt").stat().st_mtime_ns
    assert generalisation.main(argv) == 0
    assert (out / "loo_fpv_payload.pt").stat().st_mtime_ns == stamp
    # --rescore tests the saved checkpoints again and keeps what the training run wrote
    (out / "loo_fpv.json").write_text(json.dumps({**result, "payload_accuracy": -1.0}))
    assert generalisation.main([*argv, "--rescore"]) == 0
    rescored = json.loads((out / "loo_fpv.json").read_text())
    assert (out / "loo_fpv_payload.pt").stat().st_mtime_ns == stamp
    assert rescored["payload_accuracy"] == result["payload_accuracy"]
    assert rescored["train_minutes"] == result["train_minutes"] and rescored["command"] == result["command"]
    assert "--rescore" in rescored["rescored_by"]
    median = rescored["distance_rel_error_median_ge12px"]
    assert median is None or -1.0 < median < 10.0
    with pytest.raises(SystemExit):  # nothing to rescore: an argparse error naming the experiment
        generalisation.main([*argv[:-3], "loo_mavic", "--rescore"])


def test_the_control_trains_every_type_on_as_many_samples_and_tests_each_type(tmp_path):
    data = tmp_path / "data"
    generate(DatasetConfig.from_dict({"frames": 80, "sequence_length": 2, "seed": 22, "models": ["fpv", "mavic"],
                                      "weathers": ["sunny"]}), data, progress=False)
    rows = load_crops(data).rows
    out = tmp_path / "gen"
    argv = ["--train", str(data), "--test", str(data), "--out", str(out), "--epochs", "1", "--only", "all_types",
            "--payload-backbone", "mobilenet_v3_large", "--distance-width", "16", "--distance-blocks", "2",
            "--threads", "1"]
    assert generalisation.main(argv) == 0
    result = json.loads((out / "all_types.json").read_text())
    n_loo = [sum(r["model"] != t for r in rows) for t in generalisation.TYPES]
    # whole 2-frame sequences until the mean leave-one-out size is reached: at most one sequence over
    assert sum(n_loo) / len(n_loo) <= result["train_samples"] <= sum(n_loo) / len(n_loo) + 2
    assert result["train_samples"] < len(rows)
    by_type = result["by_type"]
    assert set(by_type) == set(generalisation.TYPES)
    assert by_type["fpv"]["test_samples"] == sum(r["model"] == "fpv" for r in rows)
    assert by_type["phantom"]["test_samples"] == 0
    assert result["worlds_weathers"]["test_samples"] == 0  # sunny only: no snowy/foggy test frames
    assert load_payload(out / "all_types_payload.pt").cfg.backbone == "mobilenet_v3_large"
    assert load_distance(out / "all_types_distance.pt").cfg.width == 16


def test_the_leave_one_out_figure_needs_every_row_and_the_control(tmp_path):
    row = {"payload_accuracy_ge12px": 0.9, "distance_rel_rmse_ge12px": 0.2}
    results = {f"loo_{t}": row for t in generalisation.TYPES}
    assert not generalisation.plot_leave_one_out(results, tmp_path / "a.png")
    assert not (tmp_path / "a.png").exists()
    results["all_types"] = {"by_type": {t: row for t in generalisation.TYPES}}
    assert generalisation.plot_leave_one_out(results, tmp_path / "b.png")
    assert (tmp_path / "b.png").stat().st_size > 1000


def test_bad_options_and_missing_sets_are_argparse_errors_not_tracebacks(tmp_path, capsys):
    for argv, message in ((["--only", "loo_drone"], "--only: 'loo_drone' not allowed; choose from ['loo_phantom'"),
                          (["--train", str(tmp_path / "none"), "--test", str(tmp_path / "none")],
                           "manifest.csv' does not exist"),
                          (["--epochs", "0"], "epochs: 0 is out of range")):
        with pytest.raises(SystemExit) as stop:
            generalisation.main([*argv, "--out", str(tmp_path / "out")])
        assert stop.value.code == 2 and message in capsys.readouterr().err
