"""scripts/payload_backbone_speed.py: eager against frozen latency per backbone."""

from __future__ import annotations

import json

import pytest

from tests.script_module import load_script

payload_backbone_speed = load_script("payload_backbone_speed")


def test_writes_eager_and_frozen_latency_per_backbone(tmp_path, capsys):
    out = tmp_path / "speed.json"
    assert payload_backbone_speed.main(["--backbones", "mobilenet_v3_small", "--size", "32", "--rounds", "2",
                                        "--repeats", "3", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert len(data["rounds"]) == 2 and set(data["by_backbone"]) == {"mobilenet_v3_small"}
    row = data["by_backbone"]["mobilenet_v3_small"]
    assert row["eager_ms_per_crop"] > 0 and row["frozen_ms_per_crop"] > 0 and row["parameters"] > 1e6
    assert "frozen" in capsys.readouterr().out


def test_an_unknown_backbone_is_named(capsys):
    with pytest.raises(SystemExit):
        payload_backbone_speed.main(["--backbones", "vgg16"])
    assert "vgg16" in capsys.readouterr().err
