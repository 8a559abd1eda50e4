"""The main job: one closed-loop pursuit episode on built-in defaults -> MP4, PNG, JSON."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from tqdm import tqdm

from cuav_env.config import ConfigError, EnvConfig
from cuav_env.envs.pursuit import PursuitEnv
from cuav_env.envs.views import demo_frame
from cuav_env.plotting import plot_episode
from cuav_env.recording import EpisodeLog, VideoWriter, write_json
from policies.scripted import PurePursuit, standoff_for

DEMO_DEFAULTS = {
    "world": "landscape",
    "perception": "learned",
    "target": {"model": "phantom", "payload": "hanging", "payload_color": "orange"},
}
"""What ``cuav demo`` shows on built-in defaults: the whole stack in the loop (pixels -> detector
model -> learned range and payload belief -> tracker -> chase), over a landscape."""


def run_demo(out: Path, config: EnvConfig, seed: int = 0, seconds: float = 60.0, video: bool = True,
             video_size: tuple[int, int] = (640, 360)) -> dict[str, Any]:
    """Chase with :class:`PurePursuit`; write ``onboard.mp4``, ``trajectory.png``,
    ``episode.csv`` and ``metrics.json`` into ``out``. Returns the metrics."""
    if config.obs_mode != "vector":
        raise ConfigError("obs_mode", f"{config.obs_mode!r} is not allowed for the demo; its PurePursuit policy "
                          "flies from the 'vector' observation")
    out.mkdir(parents=True, exist_ok=True)
    env = PursuitEnv(config)
    policy = PurePursuit(standoff=standoff_for(config.reward.standoff))
    steps = config.steps_in(seconds)
    log = EpisodeLog()
    writer = VideoWriter(out / "onboard.mp4", fps=config.control_hz) if video else None
    obs, info = env.reset(seed=seed)
    sim_time = render_time = 0.0
    for _ in tqdm(range(steps), desc="pursuit demo", unit="step"):
        t0 = time.perf_counter()
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        sim_time += time.perf_counter() - t0
        log.add(info, reward)
        if writer is not None:
            t0 = time.perf_counter()
            g = env.ground_frame  # its latest frame as it was taken: pose, truth and effects together
            ground = (g.camera.camera, g.pose, g.truth, g.effects) if g is not None else None
            writer.add(demo_frame(env.camera, env.camera_pose, env.truth, video_size, effects=env.effects(),
                                  detection=env.estimate.box, ground=ground,
                                  others=[tr.box for tr in env.intruder_truths if tr.box is not None]))
            render_time += time.perf_counter() - t0
        if terminated or truncated:
            break
    if writer is not None:
        writer.close()
    env.close()
    k = env.camera.intrinsics
    metrics = log.metrics(config.reward.standoff, (k.width, k.height))
    plan = config.target.flight_plan
    metrics.update({
        "scenario": config.scenario,
        "flight_plan": None if plan is None else {"file": plan, "curve": config.target.flight_plan_curve},
        "world": list(config.world),
        "perception": config.perception,
        "target": config.target.model,
        "other_targets": [{"model": tc.model, "payload": tc.payload} for tc in config.other_targets],
        "payload": config.target.payload,
        "policy": "PurePursuit",
        "seed": seed,
        "sim_steps_per_s": metrics["steps"] / sim_time if sim_time > 0 else None,
        "render_ms_per_frame": 1000.0 * render_time / max(1, metrics["steps"]) if writer is not None else None,
        "files": ["onboard.mp4", "trajectory.png", "episode.csv", "metrics.json"] if video else
                 ["trajectory.png", "episode.csv", "metrics.json"],
    })
    log.write_csv(out / "episode.csv")
    plot_episode(log, out / "trajectory.png", config.reward.standoff,
                 title=(config.scenario if plan is None else f"flight plan {Path(plan).name}, curve "
                        f"{config.target.flight_plan_curve}")
                 + f": observer chasing a {config.target.model}"
                 + (f" among {len(config.other_targets)} other intruders" if config.other_targets else "")
                 + f" (seed {seed})")
    write_json(out / "metrics.json", metrics)
    return metrics
