"""Closed-loop evaluation of a team: one policy on every observer of :class:`TeamPursuitEnv` (S1, S3, S4).

Episode ``i`` of a scenario is reset with ``seed + i``. Each observer's episode is scored as a single
observer's is (:func:`policies.evaluate.episode_figures` over its own info), so the figures read as those
of ``cuav evaluate policy``; the summary pools every observer of every episode (and gives each observer
index its own line), and counts the episodes where two observers collided.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from tqdm import tqdm

from cuav_env.envs.team import TeamPursuitEnv
from cuav_env.recording import EpisodeLog, VideoWriter
from cuav_env.team_config import TeamConfig
from perception.validation import ConfigError
from policies import EVAL_SEED
from policies.evaluate import (
    Policy,
    _flat,
    check_policy,
    check_run,
    designation_error_m,
    episode_figures,
    summarise,
)


def run_team_episode(env: TeamPursuitEnv, policies: Mapping[str, Policy], seed: int, steps: int,
                     video: VideoWriter | None = None) -> tuple[list[dict[str, Any]], dict[str, EpisodeLog]]:
    """Fly every observer with its own policy (``policies[agent]``, reset first when it has a ``reset()``) for
    up to ``steps`` steps from ``env.reset(seed=seed)``; an observer stops at its crash or lost timeout, the
    others fly on. With ``video`` (the env's ``render_mode`` 'rgb_array'), every step's :meth:`render` goes to
    it. Returns each observer's :func:`episode_figures` (over the ``steps`` planned) and its log."""
    obs, infos = env.reset(seed=seed)
    if video is not None:
        video.add(env.render())
    for agent in env.possible_agents:
        if callable(getattr(policies[agent], "reset", None)):  # a policy with memory starts the episode fresh
            policies[agent].reset()
    logs = {a: EpisodeLog() for a in env.possible_agents}
    start = {a: float(i["truth"]["distance"]) for a, i in infos.items()}
    designation_error = {a: designation_error_m(env.seats[k].estimator, env.truth(a).target.position)
                         for k, a in enumerate(env.possible_agents)}  # where drawn with an error
    last: dict[str, dict[str, Any]] = {}
    followed = dict.fromkeys(env.possible_agents, 0)  # steps the ground camera's head followed each pair
    taken = 0
    for _ in range(steps):
        if not env.agents:
            break
        obs, rewards, _, _, infos = env.step({a: policies[a](obs[a]) for a in env.agents})
        for agent, info in infos.items():
            logs[agent].add(info, rewards[agent])
        last.update(infos)
        if "ground_camera" in next(iter(infos.values())):
            followed[next(iter(infos.values()))["ground_camera"]["follows"]] += 1
            taken += 1
        if video is not None:
            video.add(env.render())
    records = []
    for k, agent in enumerate(env.possible_agents):
        figures = episode_figures(logs[agent], env.config.env, planned_steps=steps)
        info = last.get(agent, {})
        figures.update({"seed": seed, "observer": k, "target": env.config.targets[k].model,
                        "start_range_m": start[agent], "lost_timeout": bool(info.get("lost")),
                        "collided_with": info.get("collided_with")})
        if designation_error[agent] is not None:
            figures["designation_error_m"] = designation_error[agent]
        if taken:
            figures["ground_camera_followed_fraction"] = followed[agent] / taken
        if env.config.share_detections:  # the teammates' messages to this observer
            figures["datalink"] = env.datalink.received_by(k)
        records.append(figures)
    return records, logs


def evaluate_team(policy_for: Callable[[str], Policy], team_options: Mapping[str, Any] | None = None,
                  scenarios: Sequence[str] = ("chase",), episodes: int = 5, seed: int = EVAL_SEED,
                  seconds: float = 30.0, progress: bool = True,
                  on_episode: Callable[[str, int, dict[str, EpisodeLog]], None] | None = None,
                  video_dir: Path | None = None) -> dict[str, Any]:
    """Fly the team ``episodes`` seeded episodes of each scenario. ``team_options`` are
    :class:`~cuav_env.team_config.TeamConfig` fields (``env.scenario`` is set per scenario; ``max_steps``
    by ``seconds``). ``on_episode(scenario, i, logs)`` is called after each episode (e.g. to plot it). With
    ``video_dir``, the first episode of each scenario is also written as ``team_<scenario>.mp4`` there (every
    observer's onboard view, tiled; rendering draws nothing from the env's streams, so the figures are the
    same without it).
    Returns ``{"config", "overall", "by_scenario", "by_observer", "collision_episodes", "episodes", "wall_s"}``
    (and ``"datalink"``, the shared messages' counts, with ``share_detections``); ``collision_episodes`` counts
    the episodes where an observer flew into another observer."""
    scenarios = check_run(scenarios, episodes, seed, seconds)
    options = dict(team_options or {})
    env_options = options.get("env") or {}
    if not isinstance(env_options, Mapping):
        raise ConfigError("team_options.env", f"{env_options!r} is not allowed; give a mapping of EnvConfig fields")
    if "scenario" in env_options:
        raise ConfigError("team_options.env.scenario", "is set per scenario; pass scenarios=... instead")
    base = TeamConfig.from_dict(options)  # a bad option fails here, before any episode
    if any(t.flight_plan is not None for t in base.targets) and len(scenarios) > 1:
        raise ConfigError("scenarios", f"{list(scenarios)} is not allowed with a target on a flight plan: the plan "
                          "replaces every scenario's behaviour and start for it, so give one scenario")
    if base.env.obs_mode != "vector":
        raise ConfigError("env.obs_mode", f"{base.env.obs_mode!r} is not allowed here; the evaluation flies "
                          "policies from the 'vector' observation")
    agents = [f"observer_{k}" for k in range(base.pairs)]
    policies = {a: policy_for(a) for a in agents}  # made once: a .zip is read once per observer
    for agent, policy in policies.items():
        check_policy(f"policy[{agent}]", policy)
    steps = base.env.steps_in(seconds)
    records: list[dict[str, Any]] = []
    collisions = 0
    t0 = time.perf_counter()
    bar = tqdm(total=len(scenarios) * episodes, desc="team evaluation", unit="episode", disable=not progress)
    for scenario in scenarios:
        env_config = base.env.replace(scenario=scenario, render_mode="rgb_array" if video_dir else base.env.render_mode)
        env = TeamPursuitEnv(base.replace(env=env_config, max_steps=steps))
        try:
            for i in range(episodes):
                video = None
                if video_dir is not None and i == 0:
                    Path(video_dir).mkdir(parents=True, exist_ok=True)
                    video = VideoWriter(Path(video_dir) / f"team_{scenario}.mp4", fps=base.env.control_hz)
                try:
                    recs, logs = run_team_episode(env, policies, seed + i, steps, video=video)
                finally:
                    if video is not None:
                        video.close()
                records.extend({"scenario": scenario, **_flat(r)} for r in recs)
                collisions += any(str(r["collided_with"]).startswith("observer_") for r in recs)
                if on_episode is not None:
                    on_episode(scenario, i, logs)
                bar.update(1)
        finally:
            env.close()
    bar.close()
    return {"config": {"team_options": options, "scenarios": list(scenarios), "episodes": episodes, "seed": seed,
                       "seconds": seconds, "steps_per_episode": steps, "pairs": base.pairs,
                       "targets": [t.model for t in base.targets]},
            "overall": summarise(records, seed),
            "by_scenario": {s: summarise([r for r in records if r["scenario"] == s], seed) for s in scenarios},
            "by_observer": {str(k): _by_observer([r for r in records if r["observer"] == k], seed)
                            for k in range(base.pairs)},
            "collision_episodes": collisions,
            **({"datalink": _link_totals(records)} if base.share_detections else {}),
            "episodes": records, "wall_s": time.perf_counter() - t0}


def _link_totals(records: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """The teammates' messages over every observer-episode (``datalink`` counts summed), the fraction of
    those sent that were delivered, and of the measurements delivered that the tracks took."""
    totals: dict[str, Any] = {}
    for r in records:
        for name, n in r["datalink"].items():
            totals[name] = totals.get(name, 0) + n
    totals["delivered_fraction"] = totals["delivered"] / totals["sent"] if totals.get("sent") else None
    held = totals.get("measurements_delivered")
    totals["fused_fraction"] = totals["measurements_fused"] / held if held else None
    return totals


def _by_observer(records: Sequence[Mapping[str, Any]], seed: int) -> dict[str, Any]:
    """One observer index's summary, with the mean fraction of steps the ground camera followed its pair."""
    out = summarise(records, seed)
    fractions = [r["ground_camera_followed_fraction"] for r in records if "ground_camera_followed_fraction" in r]
    if fractions:
        out["ground_camera_followed_fraction"] = sum(fractions) / len(fractions)
    return out
