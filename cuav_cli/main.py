"""``cuav`` command line: demo, benchmark, dataset, edit-scenario, train, evaluate."""

from __future__ import annotations

import argparse
import json
import sys

from cuav_cli.dataset_cmd import add_dataset_parser
from cuav_cli.editor_cmd import add_edit_scenario_parser
from cuav_cli.env_options import GROUND_CAMERA_HELP, OTHER_TARGETS_HELP, other_targets, target_overrides
from cuav_cli.evaluate_tracking import add_evaluate_parser
from cuav_cli.perception_cmd import add_train_parser
from cuav_cli.perception_eval_cmd import add_evaluate_perception
from cuav_cli.policy_cmd import add_evaluate_policy, add_train_policy
from cuav_cli.speed_cmd import add_evaluate_speed
from cuav_cli.team_cmd import add_evaluate_team
from perception.validation import ConfigError, check_number, check_output

MAX_DEMO_SECONDS = 3600.0
"""The longest demo episode (s) the command accepts: an hour at 30 Hz is 108,000 steps."""


def _cmd_demo(args: argparse.Namespace) -> int:
    from cuav_cli.demo import DEMO_DEFAULTS, run_demo
    from cuav_env.config import load_env_config

    check_number("seed", args.seed, ge=0, integer=True)
    check_number("seconds", args.seconds, gt=0.0, le=MAX_DEMO_SECONDS)
    # the built-in showcase unless a config file says otherwise; command-line options win over both
    # (a config file's target options are merged with --target / --payload, not replaced)
    overrides = {} if args.config else json.loads(json.dumps(DEMO_DEFAULTS))
    for name in ("scenario", "world", "perception", "ground_camera"):
        if getattr(args, name):
            overrides[name] = getattr(args, name)
    if args.weather:
        overrides["weather"] = args.weather
    target_options = target_overrides(args)
    if target_options:
        overrides.setdefault("target", {}).update(target_options)
    others = other_targets(args.other_targets)
    if others is not None:
        overrides["other_targets"] = others
    config = load_env_config(args.config, **overrides)
    out = check_output("out", args.out, folder=True)
    metrics = run_demo(out, config, seed=args.seed, seconds=args.seconds, video=not args.no_video)
    print(json.dumps({k: metrics.get(k) for k in ("steps", "crash", "in_view_fraction", "in_standoff_fraction",
                                                  "range_m", "track_fraction", "position_error_m",
                                                  "position_nees", "final_payload_prob", "sim_steps_per_s")}, indent=2))
    print(f"wrote {', '.join(metrics['files'])} to {args.out}")
    return 0


def _cmd_benchmark(args: argparse.Namespace) -> int:
    from cuav_env.benchmark import run
    from cuav_env.recording import write_json

    check_number("steps", args.steps, ge=10, integer=True)
    check_number("rounds", args.rounds, ge=1, integer=True)
    check_number("seed", args.seed, ge=0, integer=True)
    if args.json:
        check_output("json", args.json, folder=False)
    result = run(steps=args.steps, rounds=args.rounds, seed=args.seed)
    sp = result["speed"]
    print(f"env (oracle, no render):            {sp['env_steps_per_s']:6.0f} steps/s")
    print(f"bare loop, BulletClient calls:      {sp['bare_bullet_client_steps_per_s']:6.0f} steps/s   "
          f"ratio env/bare {sp['ratio_env_over_bare_bullet_client']:.2f}")
    print(f"bare loop, raw pybullet calls:      {sp['bare_raw_steps_per_s']:6.0f} steps/s   "
          f"ratio env/bare {sp['ratio_env_over_bare_raw']:.2f} (rounds {sp['ratio_raw_min']:.2f}.."
          f"{sp['ratio_raw_max']:.2f})")
    s240 = result["speed_attitude_240hz"]
    print(f"with a 240 Hz attitude loop: {s240['env_steps_per_s']:.0f} steps/s, ratio (raw) "
          f"{s240['ratio_env_over_bare_raw']:.2f}")
    for hz, models in result["flight_quality"].items():
        for model, q in models.items():
            print(f"  attitude {hz:5.0f} Hz {model:9s} t90={q['t90_s']:.2f}s overshoot={q['overshoot_pct']:.1f}% "
                  f"hover drift={q['hover_drift_10s_m']:.4f}m")
    if args.json:
        write_json(args.json, result)
        print(f"wrote {args.json}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="cuav", description="Counter-UAV pursuit simulator and perception stack")
    sub = parser.add_subparsers(dest="command", required=True)

    demo = sub.add_parser("demo", help="closed-loop pursuit demo: MP4, trajectory PNG, metrics JSON")
    demo.add_argument("--out", default="runs/demo", help="output folder (default runs/demo)")
    demo.add_argument("--config", default=None, help="YAML file of env options (read with yaml.safe_load)")
    demo.add_argument("--scenario", default=None, help="scenario preset (chase, hover, evasive, approach_retreat, "
                      "up_down, left_right, turn_in_place, radar_cue)")
    demo.add_argument("--world", default=None, help="flat, blocks, landscape, citypark")
    demo.add_argument("--weather", default=None, nargs="+", help="sunny rainy snowy foggy clear (one per episode)")
    demo.add_argument("--perception", default=None, help="oracle, classical, learned or surrogate")
    demo.add_argument("--ground-camera", default=None, help=GROUND_CAMERA_HELP)
    demo.add_argument("--target", default=None, help="target model (phantom, quadrotor, inspire, mavic, fpv)")
    demo.add_argument("--payload", default=None, help="none, attached or hanging")
    demo.add_argument("--target-speed", type=float, default=None, help="the target's cruise speed (m/s, default 6)")
    demo.add_argument("--flight-plan", default=None, help="a flight_plan.txt: the target flies one of its curves "
                      "instead of the scenario's behaviour")
    demo.add_argument("--flight-plan-curve", type=int, default=None, help="the curve id it flies (default 1)")
    demo.add_argument("--other-targets", default=None, nargs="+", metavar="MODEL[:PAYLOAD]", help=OTHER_TARGETS_HELP)
    demo.add_argument("--seed", type=int, default=0)
    demo.add_argument("--seconds", type=float, default=60.0, help="episode length (s)")
    demo.add_argument("--no-video", action="store_true", help="skip the MP4 (much faster)")
    demo.set_defaults(func=_cmd_demo)

    bench = sub.add_parser("benchmark", help="env steps/s vs the bare PyBullet loop, flight quality")
    bench.add_argument("--steps", type=int, default=2000, help="env steps per round")
    bench.add_argument("--rounds", type=int, default=5, help="interleaved bare/env rounds")
    bench.add_argument("--seed", type=int, default=0)
    bench.add_argument("--json", default=None, help="write the results here")
    bench.set_defaults(func=_cmd_benchmark)

    add_dataset_parser(sub)
    add_edit_scenario_parser(sub)
    trainings = add_train_parser(sub)
    add_train_policy(trainings)
    evaluations = add_evaluate_parser(sub)
    add_evaluate_perception(evaluations)
    add_evaluate_speed(evaluations)
    add_evaluate_policy(evaluations)
    add_evaluate_team(evaluations)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)  # what the run records as its command
    try:
        return int(args.func(args))
    except ConfigError as err:  # a user mistake: say what and where, no traceback
        print(f"cuav {args.command}: invalid option {err}", file=sys.stderr)
        return 2
    except ValueError as err:  # bad input files, folders, ...
        print(f"cuav {args.command}: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # Ctrl-C: no traceback; long jobs resume (dataset generate) or start again
        print(f"cuav {args.command}: interrupted (dataset generate resumes where it stopped when run again with "
              "the same options)", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
