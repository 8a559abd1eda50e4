"""scripts/target_motion.py: the target's acceleration statistics that the tracker's process noise is set against."""

from __future__ import annotations

import json

import numpy as np

from tests.script_module import load_script

target_motion = load_script("target_motion")


def test_a_hovering_target_barely_accelerates_and_a_chased_one_turns_hard():
    hover = np.linalg.norm(target_motion.target_accelerations("hover", 0, 6.0, 0.2), axis=1)
    chase = np.linalg.norm(target_motion.target_accelerations("chase", 0, 30.0, 0.2), axis=1)
    assert hover.shape[0] == 6 * 30 + 1 - 6
    assert np.percentile(hover[60:], 99) < 1.0  # after the start transient
    assert chase.max() > 5.0 and np.median(chase) < 1.0  # straight legs, sharp turns at the waypoints


def test_cli_writes_the_figures(tmp_path, capsys):
    out = tmp_path / "m.json"
    assert target_motion.main(["--scenario", "chase", "--episodes", "1", "--seconds", "5", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert set(data["acceleration_percentiles_m_s2"]) == {"50", "90", "99", "100"}
    assert data["samples"] == 5 * 30 + 1 - 6
    assert "p99" in capsys.readouterr().out
    assert target_motion.main(["--episodes", "0"]) == 2
