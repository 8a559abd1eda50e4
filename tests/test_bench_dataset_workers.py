"""scripts/bench_dataset_workers.py: generation time per worker count, the folders checked identical."""

from __future__ import annotations

import json

import pytest

from tests.script_module import load_script

bench = load_script("bench_dataset_workers")


def test_writes_seconds_and_speedups_against_one_worker(tmp_path):
    out = tmp_path / "b.json"
    assert bench.main(["--frames", "8", "--seed", "3", "--workers", "1", "2", "--rounds", "1", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert set(data["seconds"]) == {"1", "2"} and all(len(v) == 1 and v[0] > 0 for v in data["seconds"].values())
    assert data["speedup_vs_one_worker"]["1"] == 1.0 and data["speedup_vs_one_worker"]["2"] > 0
    assert data["manifests_identical"] is True


def test_the_worker_counts_must_include_one(capsys):
    with pytest.raises(SystemExit):
        bench.main(["--workers", "2", "4"])
    assert "must include 1" in capsys.readouterr().err
