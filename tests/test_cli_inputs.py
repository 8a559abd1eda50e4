"""Bad command-line input is refused before any work, naming the field, the value and what is allowed."""

from __future__ import annotations

import pytest
import yaml

import cuav_cli.demo
from cuav_cli.main import main


@pytest.mark.parametrize(("argv", "message"), [
    (["evaluate", "perception", "--json", "e.json", "--generate", "8", "--seed", "1"],
     "--seed: 1 generated data the payload model"),  # the shipped classifier's first training set
    (["demo", "--seed", "-1"], "seed: -1 is out of range; allowed: >= 0"),
    (["demo", "--seconds", "inf"], "seconds: inf is not finite"),
    (["demo", "--seconds", "0"], "seconds: 0.0 is out of range; allowed: > 0.0 and <= 3600.0"),
    (["demo", "--out", "/proc/cuav_x"], "out: '/proc/cuav_x' cannot be created"),
    (["benchmark", "--steps", "0"], "steps: 0 is out of range; allowed: >= 10"),
    (["benchmark", "--rounds", "0"], "rounds: 0 is out of range; allowed: >= 1"),
    (["benchmark", "--json", "/proc/cuav_x/b.json"], "json: '/proc/cuav_x' cannot be created"),
    (["evaluate", "tracking", "--json", "t.json", "--seconds", "inf"], "seconds: inf is not finite"),
    (["evaluate", "tracking", "--json", "t.json", "--seed", "-2"], "seed: -2 is out of range"),
    (["evaluate", "speed", "--json", "/proc/cuav_x/s.json"], "json: '/proc/cuav_x' cannot be created"),
    (["evaluate", "tracking", "--json", "t.json", "--distance", "classical", "--weights-distance", "w.pt"],
     "--weights-distance: 'w.pt' given with --distance classical, which uses no weights"),
    (["dataset", "generate", "--out", "/proc/cuav_x", "--frames", "2"], "out: '/proc/cuav_x' cannot be created"),
    (["dataset", "generate", "--out", "", "--frames", "2"], "out: '' is not allowed; give an output folder"),
    (["dataset", "generate", "--out", "d", "--frames", "2", "--full-frame-width", "0"],
     "full_frame_width: 0 is out of range; allowed: >= 64"),
    (["train", "payload", "--data", "d", "--out", "p.pt", "--loss", "huber"],
     "--loss: not an option of the payload task"),
    (["train", "distance", "--data", "d", "--out", "p.pt", "--backbone", "resnet18", "--classes", "3"],
     "--backbone, --classes: not an option of the distance task"),
    (["train", "distance", "--arch", "published", "--data", "d", "--out", "p.pt", "--aim-weight", "2"],
     "--aim-weight: not an option of the published CNN"),
    (["train", "payload", "--data", "d", "--out", "/proc/cuav_x/p.pt"], "out: '/proc/cuav_x' cannot be created"),
    (["dataset", "export", "d", "--format", "published", "--classes", "payload"],
     "--classes: 'payload' given with --format published"),
    (["evaluate", "perception", "--json", "e.json", "--data", "d", "--generate", "5"],
     "--generate: 5 given with --data 'd'; give one of them"),
    (["demo", "--ground-camera", "zoom"], "ground_camera: 'zoom' is not a known preset"),
    (["demo", "--ground-camera", "default", "--perception", "oracle"],
     "ground_camera: a ground camera is not allowed with perception='oracle'"),
    (["evaluate", "policy", "--policy", "pure_pursuit", "--ground-camera", "default", "--json", "p.json"],
     "ground_camera: a ground camera is not allowed with perception='oracle'"),
])
def test_bad_input_is_named_before_any_work(argv, message, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_train_refuses_a_folder_as_its_checkpoint_before_training(tmp_path, capsys):
    (tmp_path / "ckpt").mkdir()
    assert main(["train", "payload", "--data", str(tmp_path / "nodata"), "--out", str(tmp_path / "ckpt")]) == 2
    assert f"out: {str(tmp_path / 'ckpt')!r} is a folder; expected a file name" in capsys.readouterr().err


def test_a_config_files_target_is_merged_with_the_command_line_not_replaced(tmp_path, monkeypatch):
    seen = {}

    def fake_demo(out, config, **kw):  # the demo's episode is not the point: the config it gets is
        seen["config"] = config
        return {"files": []}

    monkeypatch.setattr(cuav_cli.demo, "run_demo", fake_demo)
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump({"target": {"model": "fpv", "payload": "attached"}, "world": "flat"}))
    assert main(["demo", "--config", str(path), "--out", str(tmp_path / "o")]) == 0
    assert (seen["config"].target.model, seen["config"].target.payload) == ("fpv", "attached")
    assert main(["demo", "--config", str(path), "--out", str(tmp_path / "o"), "--payload", "hanging"]) == 0
    assert (seen["config"].target.model, seen["config"].target.payload) == ("fpv", "hanging")
    path.write_text(yaml.safe_dump({"target": {"modle": "fpv"}}))
    assert main(["demo", "--config", str(path), "--out", str(tmp_path / "o")]) == 2
    binary = tmp_path / "b.yaml"
    binary.write_bytes(b"\xff\xfe\x00garbage")
    assert main(["demo", "--config", str(binary), "--out", str(tmp_path / "o")]) == 2


def test_a_folder_given_twice_or_a_folder_as_weights_is_named(tmp_path, capsys):
    d = str(tmp_path / "d")
    assert main(["train", "payload", "--data", d, d, "--out", str(tmp_path / "p.pt")]) == 2
    assert f"data: {d!r} given more than once" in capsys.readouterr().err
    assert main(["evaluate", "speed", "--json", str(tmp_path / "s.json"), "--weights-payload", str(tmp_path)]) == 2
    assert "is a folder; expected a checkpoint file" in capsys.readouterr().err
    assert main(["evaluate", "speed", "--json", str(tmp_path / "s.json"), "--repeats", str(10**20)]) == 2
    assert "repeats: 100000000000000000000 is not allowed; expected an integer from 5 to 100000" in (
        capsys.readouterr().err)


def test_the_demo_refuses_an_observation_its_policy_cannot_fly_from(tmp_path, capsys):
    path = tmp_path / "img.yaml"
    path.write_text(yaml.safe_dump({"obs_mode": "image", "world": "flat", "perception": "oracle"}))
    assert main(["demo", "--config", str(path), "--out", str(tmp_path / "o"), "--no-video"]) == 2
    err = capsys.readouterr().err
    assert "obs_mode: 'image' is not allowed for the demo" in err and "Traceback" not in err
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())


def test_ctrl_c_ends_a_command_without_a_traceback(tmp_path, monkeypatch, capsys):
    def interrupted(out, config, **kw):
        raise KeyboardInterrupt

    monkeypatch.setattr(cuav_cli.demo, "run_demo", interrupted)
    assert main(["demo", "--out", str(tmp_path / "o"), "--world", "flat"]) == 130
    err = capsys.readouterr().err
    assert "cuav demo: interrupted" in err and "Traceback" not in err


def test_training_seeds_are_found_at_any_depth_of_a_checkpoints_metadata():
    from cuav_cli.perception_eval_cmd import training_seeds

    meta = {"data_info": {"seed": 61}, "data_info_all": {"a": {"seed": 61}, "b": {"seed": 62}},
            "init": {"data_info_all": {"c": {"seed": 1}}}, "members": [{"data_info": {"seed": 51}}, "x"]}
    assert training_seeds(meta) == {1, 51, 61, 62} and training_seeds({"command": "real data"}) == set()
