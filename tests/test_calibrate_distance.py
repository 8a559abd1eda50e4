"""scripts/calibrate_distance.py fits the scale on a held-out set and writes a checkpoint that uses it."""

from __future__ import annotations

import json

import pytest

from cuav_cli.perception_cmd import train_model
from cuav_env.dataset.config import DatasetConfig
from cuav_env.dataset.generator import generate
from perception.checkpoints import checkpoint_meta, load_distance, save_distance_ensemble
from perception.data import load_crops, shared_fx
from perception.distance.calibration import ONE_SIGMA
from perception.distance.sigma_scale import SigmaScale
from tests.script_module import load_script

calibrate = load_script("calibrate_distance")
SMALL = {"frames": 48, "sequence_length": 2, "weathers": ["sunny"], "worlds": ["flat"]}


def test_calibration_reaches_the_target_on_its_data_and_refuses_training_seeds(tmp_path, capsys):
    train, held_out = tmp_path / "train", tmp_path / "held_out"
    for folder, seed in ((train, 61), (held_out, 62)):
        generate(DatasetConfig.from_dict({**SMALL, "seed": seed}), folder, progress=False)
    single = tmp_path / "d.pt"
    train_model("distance", [train], single, input_size=32, epochs=1, batch_size=16, progress=False)
    ens = tmp_path / "ens.pt"
    save_distance_ensemble([single, single], ens, "combine")
    out, report = tmp_path / "ens_cal.pt", tmp_path / "cal.json"
    argv = [str(ens), "--data", str(held_out), "--out", str(out), "--json", str(report), "--bins", "2"]
    assert calibrate.main(argv) == 0
    result = json.loads(report.read_text())
    n = result["n"]
    assert n >= 40 and result["after"]["all"]["n"] == n
    bins = result["bins"]
    assert sum(b["before"]["n"] for b in bins) == n and bins[0]["from_px"] == 0.0  # boxes of equal width share a bin
    assert bins[0]["to_px"] == pytest.approx(bins[1]["from_px"]) and bins[1]["to_px"] is None
    for b in bins:  # each bin of widths is calibrated on its own
        assert b["after"]["within_1sigma"] == pytest.approx(ONE_SIGMA, abs=1.5 / b["after"]["n"])
    net = load_distance(out)
    # training recorded its one camera's focal length; combining and calibrating keep it
    assert net.canonical_fx == load_distance(single).canonical_fx == pytest.approx(shared_fx(load_crops(train).rows))
    assert net.sigma_scale == SigmaScale.parse(result["sigma_scale"])
    assert list(net.sigma_scale.scales) == [b["sigma_scale"] for b in bins]
    meta = checkpoint_meta(out, "distance")
    assert meta["calibration"]["command"].startswith("python scripts/calibrate_distance.py")
    assert meta["calibration"]["data"] == str(held_out) and len(meta["members"]) == 2
    assert "sigma scale" in capsys.readouterr().out
    # fitting on a training set, or calibrating twice, is refused with the reason
    for argv, message in (([str(ens), "--data", str(train)], "has generator seed 61; a calibration set needs"),
                          ([str(out), "--data", str(held_out)], "is already calibrated"),
                          ([str(ens), "--data", str(tmp_path)], "manifest.csv' does not exist; give a dataset")):
        with pytest.raises(SystemExit):
            calibrate.main([*argv, "--out", str(tmp_path / "x.pt")])
        assert message in capsys.readouterr().err
    assert not (tmp_path / "x.pt").exists()
