"""scripts/distance_tail.py: the sigma report, the type probe and the stacking test find what is
planted in synthetic data, and the script runs end to end on a small generated set."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cuav_cli.perception_cmd import train_model
from cuav_env.dataset.config import DatasetConfig
from cuav_env.dataset.generator import generate
from tests.script_module import load_script

tail = load_script("distance_tail")


def _synthetic(n: int, seed: int, planted: float) -> dict[str, np.ndarray]:
    """Samples whose log error is ``planted`` x the first feature, with the type in features 1-2."""
    rng = np.random.default_rng(seed)
    f = rng.normal(size=(n, 8)).astype(np.float32)
    model = np.where(rng.random(n) < 0.5, "fpv", "inspire")
    f[:, 1] = np.where(model == "fpv", 3.0, -3.0)
    true = rng.uniform(10, 100, n)
    d = true / np.exp(planted * f[:, 0])
    return {"f": f, "d": d, "sigma": 0.05 * d, "true": true, "w": np.full(n, 20.0),
            "geometry": rng.normal(size=(n, 7)).astype(np.float32), "cut": np.arange(n) % 10 == 0, "model": model}


def test_sigma_report_counts_the_cut_boxes_and_the_tail():
    z = _synthetic(200, 0, 0.0)
    z["d"] = np.where(z["cut"], z["true"] * 1.5, z["true"])  # only the cut boxes err, by 50 %
    z["sigma"] = np.where(z["cut"], 0.25 * z["d"], 0.05 * z["d"])
    report = tail.sigma_report(z)
    assert report["all"]["n"] == 200 and report["cut_by_border"]["n"] == 20 == report["tail"]["n"]
    assert report["cut_by_border"]["median_sigma_rel"] == pytest.approx(0.25)
    assert report["tail"]["within_1sigma"] == 0.0 and report["all"]["within_1sigma"] == pytest.approx(0.9)
    breakdown = tail.type_breakdown(z)
    assert sum(v["share_of_sq_error"] for v in breakdown.values()) == pytest.approx(1.0)
    assert all(v["rel_rmse_whole_box"] == 0.0 and v["rel_rmse_cut"] == pytest.approx(0.5) for v in breakdown.values())
    assert sum(v["n_cut"] for v in breakdown.values()) == 20


def test_the_probe_reads_a_planted_type_and_the_stacker_removes_a_planted_error():
    fit, test = _synthetic(3000, 1, 0.2), _synthetic(600, 2, 0.2)
    assert tail.type_probe(fit, {"t": test}, epochs=10, seed=0)["t"] > 0.99
    raw = np.sqrt(np.mean(((test["d"] - test["true"]) / test["true"]) ** 2))
    steps = tail.stacking(fit, {"t": test}, epochs=10, seed=0)["t"]
    assert [s["epoch"] for s in steps] == [5, 10]
    assert steps[-1]["rel_rmse_ge12px"] < 0.5 * raw  # the error was in the features: most of it goes
    assert steps[-1]["rel_rmse_lt12px"] is None  # no box < 12 px


def test_the_script_writes_its_json_on_a_small_set(tmp_path):
    data = tmp_path / "data"
    generate(DatasetConfig.from_dict({"frames": 60, "sequence_length": 2, "seed": 41, "weathers": ["sunny"]}), data,
             progress=False)
    weights = {}
    for task in ("payload", "distance"):
        weights[task] = tmp_path / f"{task}.pt"
        train_model(task, data, weights[task], classes=3, input_size=32, epochs=1, batch_size=16, progress=False)
    out = tmp_path / "tail.json"
    argv = ["--fit", str(data), "--test", str(data), "--weights-payload", str(weights["payload"]),
            "--weights-distance", str(weights["distance"]), "--epochs", "5", "--threads", "1", "--json", str(out)]
    assert tail.main(argv) == 0
    result = json.loads(out.read_text())
    per_type = result["per_type"][str(data)]["by_model"]
    assert sum(v["n"] for v in per_type.values()) == result["fit_samples"]
    assert len(result["stacking"][str(data)]) == 1
    probe = result["type_probe_accuracy_ge12px"][str(data)]
    assert probe is None or 0.0 <= probe <= 1.0
    assert result["command"].endswith(f"--json {out}")
