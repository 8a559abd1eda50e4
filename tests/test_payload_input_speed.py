"""scripts/payload_input_speed.py: the payload classifier's per-crop latency by input size."""

from __future__ import annotations

import json

import pytest

from tests.script_module import load_script

payload_input_speed = load_script("payload_input_speed")


def test_writes_latency_and_ratio_per_size(tmp_path, capsys):
    out = tmp_path / "speed.json"
    assert payload_input_speed.main(["--sizes", "32", "64", "--rounds", "2", "--repeats", "3", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert len(data["rounds"]) == 2 and set(data["by_size"]) == {"32", "64"}
    assert data["by_size"]["32"]["ratio_to_32px"] == 1.0
    for row in data["by_size"].values():
        assert 0 < row["min"] <= row["ms_per_crop"] <= row["max"]
    assert "64 px" in capsys.readouterr().out


def test_an_input_size_out_of_range_is_named(capsys):
    with pytest.raises(SystemExit):
        payload_input_speed.main(["--sizes", "8"])
    assert "input_size: 8 is out of range; allowed: >= 32 and <= 512" in capsys.readouterr().err
