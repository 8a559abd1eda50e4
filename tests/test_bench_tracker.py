"""scripts/bench_tracker.py runs and reports the bearing gate's cost beside the plain update."""

from __future__ import annotations

import json

from tests.script_module import load_script


def test_bench_tracker_reports_every_path_and_the_gate_ratio(tmp_path):
    bench = load_script("bench_tracker")
    out = bench.main(["--n", "20", "--repeats", "2", "--json", str(tmp_path / "b.json")])
    for name in ("kf_lean", "kf_filterpy", "imm_lean", "manager_1x1", "camera_meas"):
        assert out["results"][name]["best_us"] > 0
    for name in ("kf_lean_no_bearing", "imm_lean_no_bearing"):
        assert out["results"][name]["bearing_gate_cost_ratio"] > 0
    for name in ("kf_lean_consider", "imm_lean_consider"):
        assert out["results"][name]["consider_cost_ratio"] > 0
    assert json.loads((tmp_path / "b.json").read_text())["results"].keys() == out["results"].keys()
