"""``cuav train policy`` and ``cuav evaluate policy`` (logic in :mod:`policies.rl` and :mod:`policies.evaluate`)."""

from __future__ import annotations

import argparse
import json
import shlex
from pathlib import Path
from typing import Any

from cuav_cli.env_options import add_env_arguments, env_options
from perception.validation import ConfigError, check_output
from policies import EVAL_SEED, is_policy_file


def _cmd_train_policy(args: argparse.Namespace) -> int:
    from policies.rl import RLConfig, train_policy

    out = check_output("out", args.out, folder=False)
    config = RLConfig.from_dict({"algo": args.algo, "timesteps": args.timesteps, "seed": args.seed,
                                 "n_envs": args.n_envs, "subprocess": args.subprocess,
                                 "net_arch": tuple(args.net_arch), "learning_rate": args.lr,
                                 "episode_seconds": args.episode_seconds, "threads": args.threads})
    _, options = env_options(args)
    summary = train_policy(options, config, out, command="cuav " + shlex.join(args.argv))
    print(json.dumps({k: summary[k] for k in ("algo", "timesteps", "episodes", "train_wall_s", "steps_per_s",
                                              "return_first_tenth_mean", "return_last_tenth_mean")}, indent=2))
    print(f"wrote {out}, {out.with_suffix('.png')}, {out.with_suffix('.episodes.csv')}")
    return 0


def add_train_policy(trainings: argparse._SubParsersAction) -> None:
    """``cuav train policy`` (joins the ``train`` sub-commands)."""
    tr = trainings.add_parser("policy", help="a chase policy with Stable-Baselines3 (PPO, A2C, SAC, TD3) on "
                                             "CUAVPursuit-v0; .zip + learning curve")
    tr.add_argument("--out", required=True, help="policy file to write (.zip, SB3's format plus cuav_policy.json)")
    tr.add_argument("--algo", default="ppo", help="ppo (default), a2c, sac or td3")
    tr.add_argument("--timesteps", type=int, default=200_000, help="env steps to train for (default 200,000)")
    tr.add_argument("--seed", type=int, default=0)
    tr.add_argument("--n-envs", type=int, default=1, help="parallel envs (default 1)")
    tr.add_argument("--subprocess", action="store_true", help="run the envs in worker processes (SubprocVecEnv)")
    tr.add_argument("--net-arch", type=int, nargs="+", default=[64, 64], help="hidden layer widths (default 64 64)")
    tr.add_argument("--lr", type=float, default=3e-4, help="learning rate (default 3e-4)")
    tr.add_argument("--episode-seconds", type=float, default=30.0, help="training episode length (s, default 30)")
    tr.add_argument("--threads", type=int, default=1, help="torch CPU threads (default 1)")
    add_env_arguments(tr, scenario=True)
    tr.set_defaults(func=_cmd_train_policy)


def _cmd_evaluate_policy(args: argparse.Namespace) -> int:
    from cuav_env.recording import write_json
    from policies import make_policy
    from policies.evaluate import evaluate_policies, print_summary
    from policies.figures import plot_policy_comparison
    from policies.scripted import standoff_for

    json_path = check_output("json", args.json, folder=False)
    out = check_output("out", args.out, folder=True)
    config, options = env_options(args)
    options.pop("scenario", None)  # set per scenario (--scenarios)
    standoff = standoff_for(config.reward.standoff)  # the range the demo holds
    policies: dict[str, Any] = {}
    for spec in args.policy:
        name = Path(spec).stem if is_policy_file(spec) else spec
        if name in policies:
            raise ConfigError("policy", f"{spec!r} is given twice (or two files share the name {name!r})")
        policies[name] = make_policy(spec, standoff=standoff, control_hz=config.control_hz)
        learned_with = getattr(policies[name], "env_options", None)
        if learned_with is not None and learned_with.get("perception", "oracle") != options.get("perception", "oracle"):
            print(f"note: {spec} was trained with perception={learned_with.get('perception', 'oracle')!r}, "
                  f"evaluated with {options.get('perception', 'oracle')!r}")
    result = evaluate_policies(policies, options, scenarios=args.scenarios, episodes=args.episodes, seed=args.seed,
                               seconds=args.seconds)
    result["command"] = "cuav " + shlex.join(args.argv)
    result["policy_files"] = {Path(s).stem: s for s in args.policy if is_policy_file(s)}
    write_json(json_path, result)
    plot_policy_comparison(result, out / "policies.png")
    print_summary(result)
    print(f"wrote {json_path}, {out / 'policies.png'}")
    return 0


def add_evaluate_policy(evaluations: argparse._SubParsersAction) -> None:
    """``cuav evaluate policy`` (joins the ``evaluate`` sub-commands)."""
    ev = evaluations.add_parser("policy", help="closed-loop comparison of chase policies on the same seeded "
                                               "episodes of each scenario; JSON + PNG")
    ev.add_argument("--policy", required=True, nargs="+",
                    help="pure_pursuit, proportional_navigation, radar_cued_search, hover_and_watch and/or .zip files "
                         "from cuav train policy")
    ev.add_argument("--json", required=True, help="write the results here")
    ev.add_argument("--out", default="runs/evaluate_policy", help="folder for the figure")
    ev.add_argument("--scenarios", nargs="+", default=["chase", "evasive", "hover"],
                    help="scenario presets (default chase evasive hover)")
    ev.add_argument("--episodes", type=int, default=5, help="episodes per policy and scenario (default 5)")
    ev.add_argument("--seed", type=int, default=EVAL_SEED,
                    help=f"episode i is reset with seed + i for every policy (default {EVAL_SEED})")
    ev.add_argument("--seconds", type=float, default=30.0, help="episode length (s, default 30)")
    add_env_arguments(ev, scenario=False)
    ev.set_defaults(func=_cmd_evaluate_policy)
