"""scripts/generalisation.py: the leave-one-type-out protocol trains without the type and tests on it."""

from __future__ import annotations

import json

from cuav_env.dataset.config import DatasetConfig
from cuav_env.dataset.generator import generate
from perception.checkpoints import load_payload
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
