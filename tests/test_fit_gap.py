"""scripts/fit_gap.py rebuilds each training folder's split exactly as training drew it."""

from __future__ import annotations

import json
import shutil

import pytest

from cuav_cli.perception_cmd import train_model
from cuav_env.dataset.config import DatasetConfig
from cuav_env.dataset.generator import generate
from perception.checkpoints import checkpoint_meta, save_distance_ensemble
from tests.script_module import load_script

gap = load_script("fit_gap")
SMALL = {"frames": 40, "sequence_length": 2, "weathers": ["sunny"], "worlds": ["flat"]}


def test_splits_match_training_and_the_folder_is_found_by_path_or_config(tmp_path, capsys):
    first, second, other = tmp_path / "a", tmp_path / "b", tmp_path / "c"
    for folder, seed in ((first, 51), (second, 52), (other, 53)):
        generate(DatasetConfig.from_dict({**SMALL, "seed": seed}), folder, progress=False)
    weights = {task: tmp_path / f"{task}.pt" for task in ("payload", "distance")}
    for task, path in weights.items():
        train_model(task, [first, second], path, classes=3, input_size=32, epochs=1, batch_size=16, progress=False)
    out = tmp_path / "gap.json"
    counts = {"train": 0, "val": 0, "test": 0}
    for folder in (first, second):
        argv = ["--data", str(folder), "--weights-payload", str(weights["payload"]), "--weights-distance",
                str(weights["distance"]), "--threads", "1", "--json", str(out)]
        assert gap.main(argv) == 0
        result = json.loads(out.read_text())
        assert result["payload"]["folder_index"] == result["distance"]["folder_index"] == [first, second].index(folder)
        for split, n in counts.items():
            counts[split] = n + result["payload"]["splits"][split]["n"]
            assert result["distance"]["splits"][split]["n"] == result["payload"]["splits"][split]["n"]
        assert 0.0 <= result["payload"]["splits"]["train"]["accuracy"] <= 1.0
        assert result["distance"]["splits"]["train"]["rmse_m"] > 0
    # the two folders' splits add up to the joined training run's own split
    assert counts == checkpoint_meta(weights["payload"], "payload")["samples"]
    # a copy elsewhere is the same set (matched by its generator configuration); another set is named
    moved = tmp_path / "moved"
    shutil.copytree(second, moved)
    assert gap.main(["--data", str(moved), "--weights-payload", str(weights["payload"]), "--weights-distance",
                     "none", "--json", str(out)]) == 0
    assert json.loads(out.read_text())["payload"]["folder_index"] == 1 and "distance" not in json.loads(out.read_text())
    with pytest.raises(ValueError, match=f"--data: '{other}' is not among the folders"):
        gap.main(["--data", str(other), "--weights-payload", str(weights["payload"]), "--json", str(out)])
    # an ensemble's members were trained on different splits: measuring it on one split is refused
    save_distance_ensemble([weights["distance"], weights["distance"]], tmp_path / "ens.pt", "combine")
    with pytest.raises(ValueError, match="is an ensemble; its members were trained on different splits"):
        gap.main(["--data", str(first), "--weights-payload", "none", "--weights-distance", str(tmp_path / "ens.pt"),
                  "--json", str(out)])
