"""Learned chase policies: Stable-Baselines3 training on ``CUAVPursuit-v0`` and safe loading.

:func:`train_policy` trains one of SB3's algorithms as it is (PPO, A2C, SAC, TD3) on the env,
shows progress, logs every finished episode's return, and saves SB3's own ``.zip`` with a
``cuav_policy.json`` added inside it (the algorithm, network, env options, seed and time).
:func:`load_policy` reads such a file back **without executing code**: SB3's ``Algorithm.load``
unpickles parts of the file (cloudpickle), so this rebuilds the policy network from the JSON and
reads only its tensors (the zip's ``policy.pth``) with ``torch.load(weights_only=True)``.
"""

from __future__ import annotations

import io
import json
import os
import time
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from cuav_env.config import EnvConfig, load_env_config
from cuav_env.envs.spaces import action_space, observation_space
from perception.validation import Config, ConfigError, option

METADATA_NAME = "cuav_policy.json"
"""The member of the SB3 zip that :func:`train_policy` adds and :func:`load_policy` reads."""

SB3_POLICY = {"vector": "MlpPolicy", "image": "CnnPolicy", "dict": "MultiInputPolicy"}
"""The SB3 policy class for each ``obs_mode``."""


def _algorithms() -> dict[str, Any]:
    from stable_baselines3 import A2C, PPO, SAC, TD3

    return {"ppo": PPO, "a2c": A2C, "sac": SAC, "td3": TD3}


@dataclass(frozen=True)
class RLConfig(Config):
    """How :func:`train_policy` trains (the env's own options are separate)."""

    algo: str = option("ppo", choices=("ppo", "a2c", "sac", "td3"), doc="Stable-Baselines3 algorithm")
    timesteps: int = option(200_000, ge=1, doc="env steps to train for, over all envs")
    seed: int = option(0, ge=0, doc="seeds SB3, the envs and torch")
    n_envs: int = option(1, ge=1, le=64, doc="parallel envs")
    subprocess: bool = option(False, doc="run the envs in worker processes (SubprocVecEnv) instead of in turn")
    net_arch: tuple[int, ...] = option((64, 64), ge=1, le=4096, doc="hidden layer widths of the policy (and value) net")
    learning_rate: float = option(3e-4, gt=0.0, le=1.0)
    episode_seconds: float = option(30.0, gt=0.0, le=3600.0,
                                    doc="training episodes are cut (truncated) after this long")
    threads: int = option(1, ge=1, le=256, doc="torch CPU threads (process-wide)")

    def validate(self) -> None:
        if not self.net_arch:
            raise ConfigError("net_arch", "() is not allowed; give at least one layer width")


class _Progress:
    """An SB3 callback (built lazily so importing this module needs no SB3): tqdm over env steps and a
    record of every finished episode (time step, return, length) from the Monitor wrapper."""

    def __new__(cls, total: int, enabled: bool):
        from stable_baselines3.common.callbacks import BaseCallback

        class Progress(BaseCallback):
            def __init__(self) -> None:
                super().__init__()
                self.bar = None
                self.episodes: list[tuple[int, float, int]] = []

            def _on_training_start(self) -> None:
                self.bar = tqdm(total=total, desc="training policy", unit="step", disable=not enabled)

            def _on_step(self) -> bool:
                self.bar.update(self.training_env.num_envs)
                for info in self.locals.get("infos", ()):
                    ep = info.get("episode")
                    if ep is not None:
                        self.episodes.append((int(self.num_timesteps), float(ep["r"]), int(ep["l"])))
                if self.episodes:
                    recent = [r for _, r, _ in self.episodes[-20:]]
                    self.bar.set_postfix(episodes=len(self.episodes), recent_return=f"{np.mean(recent):.1f}",
                                         refresh=False)
                return True

            def _on_training_end(self) -> None:
                self.bar.close()

        return Progress()


def train_policy(env_options: Mapping[str, Any] | None, config: RLConfig, out: Path | str,
                 progress: bool = True, command: str | None = None) -> dict[str, Any]:
    """Train ``config.algo`` on ``CUAVPursuit-v0`` built from ``env_options`` and save it to ``out``
    (``.zip``), its learning curve to ``<out>.episodes.csv`` / ``<out>.png``. Returns the summary
    (also stored in the zip as ``cuav_policy.json``)."""
    import torch
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    options = dict(env_options or {})
    env_config = load_env_config(options)  # a bad option fails here, before any training
    out = Path(out)
    if out.suffix != ".zip":
        raise ConfigError("out", f"{str(out)!r} is not allowed; the policy file must end in .zip (SB3's format)")
    steps = env_config.steps_in(config.episode_seconds)
    torch.set_num_threads(config.threads)
    vec = make_vec_env("cuav_env:CUAVPursuit-v0", n_envs=config.n_envs, seed=config.seed,
                       env_kwargs={**options, "max_episode_steps": steps},
                       vec_env_cls=SubprocVecEnv if config.subprocess else DummyVecEnv)
    algo_cls = _algorithms()[config.algo]
    policy_name = SB3_POLICY[env_config.obs_mode]
    policy_kwargs = {"net_arch": list(config.net_arch)}
    # a copy: SB3 adds its own entries (A2C: optimizer_class) to the dict it is given
    model = algo_cls(policy_name, vec, learning_rate=config.learning_rate, seed=config.seed,
                     policy_kwargs=dict(policy_kwargs), device="cpu", verbose=0)
    rollout = getattr(model, "n_steps", 1) * config.n_envs  # on-policy algorithms learn in whole rollouts
    planned = -(-config.timesteps // rollout) * rollout
    callback = _Progress(planned, progress)
    t0 = time.perf_counter()
    try:
        model.learn(total_timesteps=config.timesteps, callback=callback)
    finally:
        vec.close()
    wall = time.perf_counter() - t0
    episodes = callback.episodes
    returns = np.array([r for _, r, _ in episodes], dtype=float)
    tenth = max(1, len(returns) // 10)
    summary = {
        "algo": config.algo, "sb3_policy": policy_name, "policy_kwargs": policy_kwargs,
        "rl_config": config.to_dict(), "env_options": json.loads(json.dumps(options)),
        "episode_steps": steps, "timesteps_asked": config.timesteps, "timesteps": int(model.num_timesteps),
        "train_wall_s": wall,
        "steps_per_s": model.num_timesteps / wall if wall > 0 else None, "episodes": len(episodes),
        "return_last_tenth_mean": float(returns[-tenth:].mean()) if len(returns) else None,
        "return_first_tenth_mean": float(returns[:tenth].mean()) if len(returns) else None,
        "command": command, "sb3_version": _sb3_version(),
    }
    out.parent.mkdir(parents=True, exist_ok=True)
    partial = out.with_name(out.name + ".partial.zip")  # never a half-written policy under the real name
    model.save(partial)
    with zipfile.ZipFile(partial, "a") as archive:
        archive.writestr(METADATA_NAME, json.dumps(summary, indent=2))
    os.replace(partial, out)
    _write_curve(episodes, out, title=f"{config.algo.upper()} on {env_config.scenario} "
                 f"({env_config.perception}), seed {config.seed}")
    return summary


def _sb3_version() -> str:
    import stable_baselines3

    return stable_baselines3.__version__


def _write_curve(episodes: list[tuple[int, float, int]], out: Path, title: str) -> None:
    """Every training episode's return (CSV) and the learning curve (PNG) beside the policy file."""
    import csv

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with open(out.with_suffix(".episodes.csv"), "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(("timestep", "return", "length"))
        w.writerows(episodes)
    fig, ax = plt.subplots(figsize=(8, 4.5), constrained_layout=True)
    if episodes:
        t = np.array([e[0] for e in episodes])
        r = np.array([e[1] for e in episodes])
        ax.scatter(t, r, s=6, alpha=0.35, label="episode return")
        k = max(1, len(r) // 20)
        smooth = np.convolve(r, np.ones(k) / k, mode="valid")
        ax.plot(t[k - 1:], smooth, color="tab:red", label=f"mean of {k}")
        ax.legend()
    ax.set_xlabel("env steps")
    ax.set_ylabel("episode return")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    fig.savefig(out.with_suffix(".png"), dpi=110)
    plt.close(fig)


class LearnedPolicy:
    """A trained SB3 policy as a plain callable ``obs -> action`` (deterministic by default)."""

    def __init__(self, network: Any, metadata: Mapping[str, Any], deterministic: bool = True):
        self.network = network
        self.metadata = dict(metadata)
        self.deterministic = deterministic

    @property
    def env_options(self) -> dict[str, Any]:
        """The env options it was trained with."""
        return dict(self.metadata.get("env_options") or {})

    def __call__(self, obs: np.ndarray | Mapping[str, np.ndarray]) -> np.ndarray:
        action, _ = self.network.predict(obs, deterministic=self.deterministic)
        return np.asarray(action, dtype=np.float32)


def read_metadata(path: Path | str) -> dict[str, Any]:
    """The ``cuav_policy.json`` inside a policy zip (plain JSON; nothing is unpickled)."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError("policy", f"{str(path)!r} is not a file")
    try:
        with zipfile.ZipFile(path) as archive:
            if METADATA_NAME not in archive.namelist():
                raise ConfigError("policy", f"{str(path)!r} has no {METADATA_NAME}: it was not written by "
                                  "`cuav train policy` / policies.rl.train_policy, so its network is unknown "
                                  "(SB3's own PPO.load can read it, but that unpickles code from the file)")
            text = archive.read(METADATA_NAME).decode("utf-8", errors="replace")
    except zipfile.BadZipFile:
        raise ConfigError("policy", f"{str(path)!r} is not a zip file (an SB3 policy file)") from None
    try:
        meta = json.loads(text)
    except json.JSONDecodeError as err:
        raise ConfigError("policy", f"{str(path)!r}: its {METADATA_NAME} is not valid JSON ({err.msg})") from None
    if not isinstance(meta, dict):
        raise ConfigError("policy", f"{str(path)!r}: its {METADATA_NAME} is not a JSON object")
    return meta


def _network_spec(meta: Mapping[str, Any], path: Path) -> tuple[str, str, list[int], dict[str, Any]]:
    """(algo, SB3 policy name, net_arch, observation options) from the metadata, each checked."""
    algos = _algorithms()
    algo = meta.get("algo")
    if algo not in algos:
        raise ConfigError("policy", f"{str(path)!r} records algo {algo!r}; allowed: {sorted(algos)}")
    name = meta.get("sb3_policy")
    if name not in SB3_POLICY.values():
        raise ConfigError("policy", f"{str(path)!r} records sb3_policy {name!r}; allowed: "
                          f"{sorted(SB3_POLICY.values())}")
    kwargs = meta.get("policy_kwargs")
    arch = kwargs.get("net_arch") if isinstance(kwargs, dict) and set(kwargs) == {"net_arch"} else None
    if (not isinstance(arch, list) or not 1 <= len(arch) <= MAX_LAYERS
            or not all(isinstance(w, int) and not isinstance(w, bool) and 1 <= w <= MAX_WIDTH for w in arch)):
        raise ConfigError("policy", f"{str(path)!r} records policy_kwargs {kwargs!r}; allowed: {{'net_arch': "
                          f"[1 to {MAX_LAYERS} widths of 1..{MAX_WIDTH}]}}")
    options = meta.get("env_options") or {}
    if not isinstance(options, dict):
        raise ConfigError("policy", f"{str(path)!r} records env_options {options!r}; expected a mapping")
    return algo, name, arch, options


def _trained_space(env_config: EnvConfig) -> Any:
    """The observation space the network was built on: SB3 trains image policies on channel-first
    copies of channel-last images (its VecTransposeImage wrapper), so the loader must too."""
    from gymnasium import spaces
    from stable_baselines3.common.preprocessing import is_image_space, is_image_space_channels_first
    from stable_baselines3.common.vec_env import VecTransposeImage

    space = observation_space(env_config.obs_mode, env_config.image_size, env_config.crop_size)

    def transpose(s: Any) -> Any:
        return VecTransposeImage.transpose_space(s) if is_image_space(s) and not is_image_space_channels_first(s) else s

    if isinstance(space, spaces.Dict):
        return spaces.Dict({k: transpose(v) for k, v in space.spaces.items()})
    return transpose(space)


def _policy_tensors(path: Path) -> dict[str, Any]:
    """The network's state dict from the zip's ``policy.pth``, read here with
    ``torch.load(weights_only=True)`` whatever SB3 version is installed."""
    import torch

    with zipfile.ZipFile(path) as archive:
        if "policy.pth" not in archive.namelist():
            raise ConfigError("policy", f"{str(path)!r} holds no policy.pth (members: {sorted(archive.namelist())})")
        data = archive.read("policy.pth")
    try:
        state = torch.load(io.BytesIO(data), map_location="cpu", weights_only=True)
    except Exception as err:  # noqa: BLE001 - torch raises several kinds for a file that is not tensors
        raise ConfigError("policy", f"{str(path)!r}: its policy.pth is not a plain tensor file "
                          f"({type(err).__name__}: {str(err).splitlines()[0][:200]})") from None
    if not isinstance(state, dict):
        raise ConfigError("policy", f"{str(path)!r}: its policy.pth holds {type(state).__name__}, not a state dict")
    return state


MAX_LAYERS = 8
"""The most hidden layers the loader builds (a guard against a file that asks for a huge network)."""
MAX_WIDTH = 4096
"""The widest hidden layer the loader builds."""


def load_policy(path: Path | str, deterministic: bool = True) -> LearnedPolicy:
    """A policy saved by :func:`train_policy`, rebuilt from its metadata; only tensors are read
    from the file (``weights_only=True``). A file whose metadata or tensors do not fit gives a
    ConfigError naming the mismatch."""
    path = Path(path)
    meta = read_metadata(path)
    algo, name, arch, options = _network_spec(meta, path)
    # only the observation's options: the rest (files it was trained with, say) need not exist here
    env_config = EnvConfig.from_dict({k: options[k] for k in ("obs_mode", "image_size", "crop_size") if k in options})
    if SB3_POLICY[env_config.obs_mode] != name:
        raise ConfigError("policy", f"{str(path)!r} records sb3_policy {name!r} for obs_mode "
                          f"{env_config.obs_mode!r}, which trains {SB3_POLICY[env_config.obs_mode]!r}")
    policy_cls = _algorithms()[algo].policy_aliases[name]
    network = policy_cls(_trained_space(env_config), action_space(), lambda _: 0.0, net_arch=arch)
    state = _policy_tensors(path)
    try:
        network.load_state_dict(state)
    except RuntimeError as err:
        first = str(err).splitlines()[0]
        raise ConfigError("policy", f"{str(path)!r}: its tensors do not fit the network its metadata describes "
                          f"(net_arch {arch}): {first}") from None
    network.set_training_mode(False)
    return LearnedPolicy(network, meta, deterministic=deterministic)
