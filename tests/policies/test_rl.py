"""SB3 training on the env and the safe loader: round trip, determinism, metadata and errors."""

from __future__ import annotations

import json
import zipfile

import numpy as np
import pytest

from cuav_cli.main import main
from cuav_env.envs.spaces import vector_space
from perception.validation import ConfigError
from policies import make_policy
from policies.rl import METADATA_NAME, RLConfig, load_policy, read_metadata, train_policy


@pytest.fixture(scope="module")
def ppo_file(tmp_path_factory):
    out = tmp_path_factory.mktemp("ppo") / "ppo.zip"
    summary = train_policy({"scenario": "hover"}, RLConfig(timesteps=256, episode_seconds=2.0, seed=3), out,
                           progress=False)
    return out, summary


def _observations(n: int = 8) -> np.ndarray:
    space = vector_space()
    space.seed(0)
    return np.stack([space.sample() * 0.3 for _ in range(n)])


def test_the_safe_loader_acts_as_sb3_does(ppo_file):
    from stable_baselines3 import PPO

    out, _ = ppo_file
    ours = load_policy(out)
    theirs = PPO.load(out, device="cpu")  # our own file: unpickling it is fine in a test
    for obs in _observations():
        np.testing.assert_allclose(ours(obs), theirs.predict(obs, deterministic=True)[0], rtol=0, atol=1e-6)
    assert ours(_observations()[0]).shape == (4,) and ours(_observations()[0]).dtype == np.float32


def test_training_writes_its_record_and_learning_curve(ppo_file):
    out, summary = ppo_file
    meta = read_metadata(out)
    assert meta == json.loads(json.dumps(summary))
    assert meta["algo"] == "ppo" and meta["env_options"] == {"scenario": "hover"} and meta["episode_steps"] == 60
    assert meta["timesteps"] >= 256 and meta["episodes"] >= 1 and meta["rl_config"]["seed"] == 3
    rows = out.with_suffix(".episodes.csv").read_text().splitlines()
    assert rows[0] == "timestep,return,length" and len(rows) == meta["episodes"] + 1
    assert all(int(r.split(",")[2]) <= 60 for r in rows[1:])  # cut at episode_seconds
    assert out.with_suffix(".png").stat().st_size > 5_000
    assert make_policy(str(out)).metadata["algo"] == "ppo"


def test_training_is_deterministic_with_its_seed(ppo_file, tmp_path):
    out, _ = ppo_file
    again = tmp_path / "again.zip"
    train_policy({"scenario": "hover"}, RLConfig(timesteps=256, episode_seconds=2.0, seed=3), again, progress=False)
    a, b = load_policy(out), load_policy(again)
    for obs in _observations():
        np.testing.assert_array_equal(a(obs), b(obs))


@pytest.mark.parametrize("algo, options", [
    ("sac", {}), ("td3", {}), ("a2c", {}),
    ("a2c", {"obs_mode": "image", "image_size": [64, 36]}),  # SB3 trains images channel-first
    ("a2c", {"obs_mode": "dict", "crop_size": 36}),
])
def test_every_algorithm_and_observation_round_trips(tmp_path, algo, options):
    from cuav_env.config import load_env_config
    from cuav_env.envs.spaces import observation_space
    from policies.rl import _algorithms

    out = tmp_path / f"{algo}.zip"
    train_policy(options, RLConfig(algo=algo, timesteps=20, episode_seconds=1.0, net_arch=(16, 16)), out,
                 progress=False)
    ours, theirs = load_policy(out), _algorithms()[algo].load(out, device="cpu")
    cfg = load_env_config(options)
    space = observation_space(cfg.obs_mode, cfg.image_size, cfg.crop_size)
    space.seed(1)
    for _ in range(3):
        obs = space.sample()
        np.testing.assert_allclose(ours(obs), theirs.predict(obs, deterministic=True)[0], atol=1e-6)


def test_another_seed_trains_another_policy_and_whole_rollouts_are_trained(ppo_file, tmp_path):
    out, summary = ppo_file
    assert summary["timesteps_asked"] == 256 and summary["timesteps"] == 2048  # PPO's rollout: 2048 steps
    other = tmp_path / "other.zip"
    train_policy({"scenario": "hover"}, RLConfig(timesteps=256, episode_seconds=2.0, seed=4), other, progress=False)
    a, b = load_policy(out), load_policy(other)
    assert any(not np.array_equal(a(obs), b(obs)) for obs in _observations())


def test_parallel_envs_in_worker_processes(tmp_path):
    out = tmp_path / "par.zip"
    summary = train_policy({"scenario": "hover"}, RLConfig(algo="a2c", timesteps=40, n_envs=2, subprocess=True,
                                                           episode_seconds=0.5), out, progress=False)
    assert summary["timesteps"] == 40 and summary["episodes"] >= 2  # 15-step episodes in both workers
    assert load_policy(out)(_observations(1)[0]).shape == (4,)


def test_files_that_are_not_ours_are_refused_clearly(tmp_path, ppo_file):
    with pytest.raises(ConfigError, match="is not a file"):
        load_policy(tmp_path / "missing.zip")
    (tmp_path / "text.zip").write_text("not a zip")
    with pytest.raises(ConfigError, match="is not a zip file"):
        load_policy(tmp_path / "text.zip")
    foreign = tmp_path / "foreign.zip"
    with zipfile.ZipFile(foreign, "w") as z:
        z.writestr("data", "{}")
    with pytest.raises(ConfigError, match=f"has no {METADATA_NAME}"):
        load_policy(foreign)
    # metadata that describes another network than the tensors
    out, _ = ppo_file
    wrong = tmp_path / "wrong.zip"
    with zipfile.ZipFile(out) as src, zipfile.ZipFile(wrong, "w") as dst:
        for name in src.namelist():
            data = src.read(name)
            if name == METADATA_NAME:
                meta = json.loads(data)
                meta["policy_kwargs"] = {"net_arch": [32]}
                data = json.dumps(meta).encode()
            dst.writestr(name, data)
    with pytest.raises(ConfigError, match="do not fit the network"):
        load_policy(wrong)
    # tensors that are not plain tensors: torch.load(weights_only=True) refuses them, nothing runs
    marker = tmp_path / "ran.txt"

    class Payload:
        def __reduce__(self):
            return (open, (str(marker), "w"))

    import io

    import torch

    buf = io.BytesIO()
    torch.save({"w": Payload()}, buf)
    for member, data, message in [("policy.pth", buf.getvalue(), "not a plain tensor file"),
                                  (None, b"", "holds no policy.pth")]:
        crafted = tmp_path / "crafted.zip"
        with zipfile.ZipFile(out) as src, zipfile.ZipFile(crafted, "w") as dst:
            for name in src.namelist():
                if name == "policy.pth":
                    if member is not None:
                        dst.writestr(name, data)
                else:
                    dst.writestr(name, src.read(name))
        with pytest.raises(ConfigError, match=message):
            load_policy(crafted)
    assert not marker.exists()
    # crafted metadata: refused as such, never a raw error from deep inside SB3 or torch
    for text, message in [("{not json", "is not valid JSON"), ("[1, 2]", "is not a JSON object"),
                          ('{"algo": "ppo", "sb3_policy": "FooPolicy"}', "records sb3_policy 'FooPolicy'"),
                          ('{"algo": "ppo", "sb3_policy": "MlpPolicy", "policy_kwargs": {"net_arch": [64], '
                           '"activation_fn": "os.system"}}', "records policy_kwargs"),
                          ('{"algo": "ppo", "sb3_policy": "MlpPolicy", "policy_kwargs": {"net_arch": [100000000]}}',
                           "records policy_kwargs"),
                          ('{"algo": "ppo", "sb3_policy": "CnnPolicy", "policy_kwargs": {"net_arch": [64, 64]}}',
                           "for obs_mode 'vector'")]:
        crafted = tmp_path / "crafted.zip"
        with zipfile.ZipFile(out) as src, zipfile.ZipFile(crafted, "w") as dst:
            for name in src.namelist():
                dst.writestr(name, text if name == METADATA_NAME else src.read(name))
        with pytest.raises(ConfigError, match=message):
            load_policy(crafted)


@pytest.mark.parametrize("changes, field", [({"algo": "dqn"}, "algo"), ({"timesteps": 0}, "timesteps"),
                                            ({"net_arch": ()}, "net_arch"), ({"n_envs": 0}, "n_envs")])
def test_bad_training_options_name_the_field(changes, field):
    with pytest.raises(ConfigError) as err:
        RLConfig.from_dict(changes)
    assert err.value.field == field


def test_the_output_must_be_a_zip(tmp_path):
    with pytest.raises(ConfigError, match="must end in .zip"):
        train_policy({}, RLConfig(timesteps=10), tmp_path / "policy.pt", progress=False)


def test_the_commands_train_and_compare(tmp_path, capsys):
    out = tmp_path / "p.zip"
    assert main(["train", "policy", "--out", str(out), "--timesteps", "64", "--episode-seconds", "1",
                 "--scenario", "hover"]) == 0
    assert read_metadata(out)["command"].startswith("cuav train policy --out")
    js = tmp_path / "eval.json"
    assert main(["evaluate", "policy", "--policy", "pure_pursuit", str(out), "--scenarios", "hover", "--episodes",
                 "1", "--seconds", "1", "--json", str(js), "--out", str(tmp_path / "figs")]) == 0
    result = json.loads(js.read_text())
    assert set(result["by_policy"]) == {"pure_pursuit", "p"} and result["policy_files"] == {"p": str(out)}
    assert result["config"]["seed"] == 1000 and (tmp_path / "figs" / "policies.png").is_file()
    assert main(["evaluate", "policy", "--policy", "nope", "--json", str(js)]) == 2
    assert "policy: 'nope' is not allowed" in capsys.readouterr().err


def test_a_policy_loads_where_the_files_it_was_trained_with_are_gone(tmp_path):
    from cuav_env.scenarios.flight_plan import write_flight_plan

    plan = write_flight_plan(tmp_path / "plan.txt", {1: np.array([[30.0, 0.0, 25.0], [60.0, 0.0, 25.0]])})
    out = tmp_path / "p.zip"
    train_policy({"target": {"flight_plan": str(plan)}}, RLConfig(timesteps=64, episode_seconds=1.0), out,
                 progress=False)
    plan.unlink()
    policy = load_policy(out)
    assert policy.env_options["target"]["flight_plan"] == str(plan)
    assert policy(_observations(1)[0]).shape == (4,)
