"""scripts/payload_variants.py (driver: variant_study.py): a named variant set, one variant of it,
the thread count recorded in the variant's spec, and a named error for an unknown variant."""

from __future__ import annotations

import json
import sys

import pytest

from cuav_env.dataset.config import DatasetConfig
from cuav_env.dataset.generator import generate
from tests.script_module import SCRIPTS, load_script


def test_the_backbone_study_trains_the_chosen_variant_and_records_its_threads(tmp_path, monkeypatch, capsys):
    monkeypatch.syspath_prepend(str(SCRIPTS))  # the scripts import their shared driver by file name
    variants = load_script("payload_variants")
    data = tmp_path / "data"
    generate(DatasetConfig.from_dict({"frames": 48, "sequence_length": 2, "seed": 41, "weathers": ["sunny"]}), data,
             progress=False)
    out = tmp_path / "study.json"
    base = ["payload_variants.py", "--train", str(data), "--test", str(data), "--epochs", "1", "--threads", "1",
            "--variants", "backbones", "--json", str(out)]
    monkeypatch.setattr(sys, "argv", [*base, "--only", "mobilenet_v3_small x1.5"])
    assert variants.main() == 0
    result = json.loads(out.read_text())
    assert list(result["variants"]) == ["mobilenet_v3_small x1.5"]
    r = result["variants"]["mobilenet_v3_small x1.5"]
    assert r["spec"] == {"arch": {"num_classes": 3, "width_mult": 1.5}, "train": {"threads": 1}}
    assert 0.0 <= r["accuracy"] <= 1.0 and r["epochs_run"] == 1
    assert set(variants.BACKBONE_VARIANTS) >= {"mobilenet_v3_small (shipped)", "resnet18"}
    monkeypatch.setattr(sys, "argv", [*base, "--only", "vgg16"])
    with pytest.raises(SystemExit):
        variants.main()
    assert "--only: ['vgg16'] are not variants" in capsys.readouterr().err
