"""Closed-loop evaluation of a team: one policy on every observer of :class:`TeamPursuitEnv` (S1, S3, S4).

Episode ``i`` of a scenario is reset with ``seed + i``. Each observer's episode is scored as a single
observer's is (:func:`policies.evaluate.episode_figures` over its own info), so the figures read as those
of ``cuav evaluate policy``; the summary pools every observer of every episode (and gives each observer
index its own line), and counts the episodes where two observers collided.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from tqdm import tqdm

from cuav_env.envs.team import TeamPursuitEnv
from cuav_env.recording import EpisodeLog
from cuav_env.team_config import TeamConfig
from perception.validation import ConfigError
from policies import EVAL_SEED
from policies.evaluate import Policy, _flat, check_policy, check_run, episode_figures, summarise


def run_team_episode(env: TeamPursuitEnv, policy_for: Callable[[str], Policy], seed: int, steps: int
                     ) -> tuple[list[dict[str, Any]], dict[str, EpisodeLog]]:
    """Fly every observer with its own ``policy_for(agent)`` for up to ``steps`` steps from
    ``env.reset(seed=seed)``; an observer stops at its crash or lost timeout, the others fly on.
    Returns each observer's :func:`episode_figures` (over the ``steps`` planned) and its log."""
    obs, infos = env.reset(seed=seed)
    policies = {a: policy_for(a) for a in env.possible_agents}
    logs = {a: EpisodeLog() for a in env.possible_agents}
    start = {a: float(i["truth"]["distance"]) for a, i in infos.items()}
    for _ in range(steps):
        if not env.agents:
            break
        obs, rewards, _, _, infos = env.step({a: policies[a](obs[a]) for a in env.agents})
        for agent, info in infos.items():
            logs[agent].add(info, rewards[agent])
    records = []
    for k, agent in enumerate(env.possible_agents):
        figures = episode_figures(logs[agent], env.config.env, planned_steps=steps)
        figures.update({"seed": seed, "observer": k, "target": env.config.targets[k].model,
                        "start_range_m": start[agent]})
        records.append(figures)
    return records, logs


def evaluate_team(policy_for: Callable[[str], Policy], team_options: Mapping[str, Any] | None = None,
                  scenarios: Sequence[str] = ("chase",), episodes: int = 5, seed: int = EVAL_SEED,
                  seconds: float = 30.0, progress: bool = True,
                  on_episode: Callable[[str, int, dict[str, EpisodeLog]], None] | None = None) -> dict[str, Any]:
    """Fly the team ``episodes`` seeded episodes of each scenario. ``team_options`` are
    :class:`~cuav_env.team_config.TeamConfig` fields (``env.scenario`` is set per scenario; ``max_steps``
    by ``seconds``). ``on_episode(scenario, i, logs)`` is called after each episode (e.g. to plot it).
    Returns ``{"config", "overall", "by_scenario", "by_observer", "collision_episodes", "episodes", "wall_s"}``."""
    scenarios = check_run(scenarios, episodes, seed, seconds)
    options = dict(team_options or {})
    env_options = dict(options.get("env") or {})
    if "scenario" in env_options:
        raise ConfigError("team_options.env.scenario", "is set per scenario; pass scenarios=... instead")
    base = TeamConfig.from_dict(options)  # a bad option fails here, before any episode
    if base.env.obs_mode != "vector":
        raise ConfigError("env.obs_mode", f"{base.env.obs_mode!r} is not allowed here; the evaluation flies "
                          "policies from the 'vector' observation")
    check_policy("policy", policy_for("observer_0"))
    steps = base.env.steps_in(seconds)
    records: list[dict[str, Any]] = []
    collisions = 0
    t0 = time.perf_counter()
    bar = tqdm(total=len(scenarios) * episodes, desc="team evaluation", unit="episode", disable=not progress)
    for scenario in scenarios:
        env = TeamPursuitEnv(base.replace(env=base.env.replace(scenario=scenario), max_steps=steps))
        try:
            for i in range(episodes):
                recs, logs = run_team_episode(env, policy_for, seed + i, steps)
                records.extend({"scenario": scenario, **_flat(r)} for r in recs)
                collisions += sum(log.crash == "collision" for log in logs.values()) >= 2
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
            "by_observer": {str(k): summarise([r for r in records if r["observer"] == k], seed)
                            for k in range(base.pairs)},
            "collision_episodes": collisions,
            "episodes": records, "wall_s": time.perf_counter() - t0}
