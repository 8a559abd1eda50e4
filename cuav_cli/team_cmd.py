"""``cuav evaluate team``: one policy on every observer of a team (logic in :mod:`policies.team_evaluate`)."""

from __future__ import annotations

import argparse
import shlex
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from cuav_cli.env_options import add_env_arguments, env_options, other_targets
from perception.validation import ConfigError, check_number, check_output
from policies import EVAL_SEED


def _cmd_evaluate_team(args: argparse.Namespace) -> int:
    from cuav_env.recording import write_json
    from policies import make_policy
    from policies.scripted import standoff_for
    from policies.team_evaluate import evaluate_team
    from policies.team_figures import plot_team_episode

    json_path = check_output("json", args.json, folder=False)
    out = check_output("out", args.out, folder=True)
    config, env = env_options(args)
    env.pop("scenario", None)  # set per scenario (--scenarios)
    targets = other_targets(args.targets, "--targets")
    if args.pairs is not None:
        if targets is not None:
            raise ConfigError("pairs", "is not allowed with --targets; the pairs' targets are the --config's drones")
        targets, env = drawn_pairs(env, args.pairs)
    follows = args.ground_camera_follows
    options: dict[str, Any] = {"targets": targets, "spacing_m": args.spacing,
                               "spread_m": args.spread, "ground_camera_follows": follows,
                               "share_detections": True if args.share_detections else None,
                               "datalink": datalink_options(args), "env": env}
    options = {k: v for k, v in options.items() if v is not None}
    standoff = standoff_for(config.reward.standoff)
    make_policy(args.policy, standoff=standoff, control_hz=config.control_hz)  # a bad name fails before any work
    figures: list[Path] = []

    def plot_first(scenario: str, i: int, logs: Mapping[str, Any]) -> None:
        if i == 0:
            figures.append(out / f"team_{scenario}.png")
            plot_team_episode(logs, figures[-1], config.reward.standoff,
                              title=f"{args.policy} on each of {len(logs)} observers, scenario {scenario}, seed "
                                    f"{args.seed}, perception {config.perception}")

    result = evaluate_team(lambda agent: make_policy(args.policy, standoff=standoff, control_hz=config.control_hz),
                           options, scenarios=args.scenarios, episodes=args.episodes, seed=args.seed,
                           seconds=args.seconds, on_episode=plot_first, video_dir=out if args.video else None)
    result["command"] = "cuav " + shlex.join(args.argv)
    result["policy"] = args.policy
    write_json(json_path, result)
    print_team_summary(result)
    videos = [out / f"team_{s}.mp4" for s in args.scenarios] if args.video else []
    print(f"wrote {json_path}, {', '.join(str(f) for f in [*figures, *videos])}")
    return 0


def datalink_options(args: argparse.Namespace) -> dict[str, Any] | None:
    """``TeamConfig.datalink`` from --datalink (a preset) and the --link-* flags (which win), or None."""
    fields = {name: value for name, value in (("latency_steps", args.link_latency_steps),
                                              ("loss_probability", args.link_loss),
                                              ("max_range_m", args.link_range),
                                              ("burst_length_steps", args.link_burst_steps)) if value is not None}
    if args.datalink is None and not fields:
        return None
    return {**({"preset": args.datalink} if args.datalink else {}), **fields}


def drawn_pairs(env: dict[str, Any], pairs: int) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """The first ``pairs`` drones of a config whose target flies a flight-plan curve (a scenario from
    ``cuav edit-scenario``: its target, then its other_targets) as the team's targets, one observer each;
    the rest stay intruders. Returns (targets, env options without the target)."""
    drones = [env.get("target") or {}, *(env.get("other_targets") or [])]
    if not drones[0].get("flight_plan"):
        raise ConfigError("pairs", "needs a --config whose target flies a flight_plan curve (cuav edit-scenario "
                                   "writes one); without one give --targets")
    check_number("pairs", pairs, ge=1, integer=True)
    if pairs > len(drones):
        raise ConfigError("pairs", f"{pairs} is not allowed: the --config has {len(drones)} drone(s) (its target "
                                   "and other_targets)")
    rest = {k: v for k, v in env.items() if k != "target"}
    rest["other_targets"] = drones[pairs:]
    return drones[:pairs], rest


def print_team_summary(result: Mapping[str, Any]) -> None:
    """The summary as text: one row per scenario, per observer and overall."""
    cfg = result["config"]
    print(f"team evaluation: {cfg['pairs']} observer/target pairs ({', '.join(cfg['targets'])}), "
          f"{cfg['episodes']} episode(s) x {len(cfg['scenarios'])} scenario(s), {cfg['seconds']:g} s each, seeds "
          f"{cfg['seed']}..{cfg['seed'] + cfg['episodes'] - 1}; episodes where observers collided: "
          f"{result['collision_episodes']}")
    print(f"  {'':20s} {'in view':>8s} {'in band':>8s} {'track':>6s} {'3D RMSE m':>9s} "
          f"{'NEES p50':>8s} {'in χ²95':>7s} {'on other':>8s} {'crashes':>7s}")

    def fmt(s: Mapping[str, Any], name: str, spec: str) -> str:
        return "n/a" if s[name]["mean"] is None else format(s[name]["mean"], spec)

    rows = [*((f"scenario {k}", s) for k, s in result["by_scenario"].items()),
            *((f"observer_{k}", s) for k, s in result["by_observer"].items()), ("all", result["overall"])]
    for label, s in rows:
        print(f"  {label:20s} {fmt(s, 'in_view_fraction', '.3f'):>8s} {fmt(s, 'in_standoff_fraction', '.3f'):>8s} "
              f"{fmt(s, 'track_fraction', '.3f'):>6s} {fmt(s, 'position_rmse_m', '.2f'):>9s} "
              f"{fmt(s, 'position_nees_median', '.2f'):>8s} {fmt(s, 'nees_within_95_fraction', '.3f'):>7s} "
              f"{fmt(s, 'other_target_fraction', '.3f'):>8s} {int(round(s['crashed']['mean'] * s['episodes'])):>7d}")
    followed = {k: s["ground_camera_followed_fraction"] for k, s in result["by_observer"].items()
                if "ground_camera_followed_fraction" in s}
    if followed:
        print("  the ground camera followed: " + ", ".join(f"observer_{k} {v:.3f}" for k, v in followed.items())
              + " of the steps")
    link = result.get("datalink")
    if link and link.get("sent"):
        fused = "n/a" if link["fused_fraction"] is None else f"{link['fused_fraction']:.3f}"
        print(f"  shared camera messages: {link['sent']} sent, {link['lost']} lost, {link['out_of_range']} out of "
              f"range, {link['delivered']} delivered ({link['delivered_fraction']:.3f}); of their "
              f"{link['measurements_delivered']} measurements the tracks took {link['measurements_fused']} ({fused})")


def _pair_or_name(value: str) -> int | str:
    """``--ground-camera-follows``: a pair index as an int, a name (``least_seen``) as it is (TeamConfig checks it)."""
    return int(value) if value.isdigit() else value


def add_evaluate_team(evaluations: argparse._SubParsersAction) -> None:
    """``cuav evaluate team`` (joins the ``evaluate`` sub-commands)."""
    # no abbreviations: --target (the single env's flag) must not be read as --targets
    ev = evaluations.add_parser("team", allow_abbrev=False,
                                help="one observer per target in one airspace (SPEC S1/S3/S4): a policy on every "
                                     "observer over seeded episodes; JSON + PNG")
    ev.add_argument("--policy", default="pure_pursuit",
                    help="pure_pursuit (default), proportional_navigation, radar_cued_search, hover_and_watch or a "
                         ".zip from cuav train policy; every observer flies its own copy")
    ev.add_argument("--targets", nargs="+", default=None, metavar="MODEL[:PAYLOAD]",
                    help="one observer is sent after each (default phantom phantom; 1 to 5)")
    ev.add_argument("--pairs", type=int, default=None,
                    help="instead of --targets: the first N drones of the --config (its target, then its "
                         "other_targets; e.g. a scenario drawn with cuav edit-scenario) each get an observer, "
                         "flying their drawn paths; the rest stay intruders")
    ev.add_argument("--spacing", type=float, default=None, help="the observers start at least this far apart "
                                                                 "(m, default 40)")
    ev.add_argument("--spread", type=float, default=None, help="observers after the first start within this "
                                                                "radius of the first's start (m, default 100)")
    ev.add_argument("--ground-camera-follows", default=None, metavar="PAIR|least_seen", type=_pair_or_name,
                    help="with --ground-camera (one camera, every observer's pipeline reads its frames): the pair "
                         "whose belief its head follows (default 0), or least_seen (the pair whose observer has "
                         "gone longest without its target in view)")
    ev.add_argument("--share-detections", action="store_true",
                    help="each observer's pipeline also fuses the others' camera measurements (over --datalink, "
                         "ideal by default: one step late; sensor perception modes only)")
    ev.add_argument("--datalink", default=None, metavar="PRESET",
                    help="with --share-detections: the link, 'ideal' (default: one step late, no loss, any range), "
                         "'degraded' (6 steps, 20 %% loss, 300 m) or 'fading' (the same losses in fades of 15 steps "
                         "on average)")
    ev.add_argument("--link-latency-steps", type=int, default=None, metavar="N",
                    help="with --share-detections: control steps from a frame to its arrival (default 1, at most "
                         "60)")
    ev.add_argument("--link-loss", type=float, default=None, metavar="P",
                    help="with --share-detections: probability that a frame's message to a teammate is lost")
    ev.add_argument("--link-range", type=float, default=None, metavar="M",
                    help="with --share-detections: no messages between observers farther apart than this (m)")
    ev.add_argument("--link-burst-steps", type=float, default=None, metavar="L",
                    help="with --share-detections and a loss: losses come in fades, runs of L control steps on "
                         "average on each pair's link (a Gilbert-Elliott channel; default: independent losses)")
    ev.add_argument("--json", required=True, help="write the results here")
    ev.add_argument("--out", default="runs/evaluate_team", help="folder for the figures (the first episode of each "
                                                                "scenario)")
    ev.add_argument("--video", action="store_true", help="also write the first episode of each scenario as "
                                                           "team_<scenario>.mp4 (every onboard view, tiled)")
    ev.add_argument("--scenarios", nargs="+", default=["chase"], help="scenario presets (default chase)")
    ev.add_argument("--episodes", type=int, default=5, help="episodes per scenario (default 5)")
    ev.add_argument("--seed", type=int, default=EVAL_SEED, help=f"episode i is reset with seed + i (default "
                                                                  f"{EVAL_SEED})")
    ev.add_argument("--seconds", type=float, default=30.0, help="episode length (s, default 30)")
    add_env_arguments(ev, scenario=False, target=False)  # the targets are --targets
    ev.set_defaults(func=_cmd_evaluate_team)
