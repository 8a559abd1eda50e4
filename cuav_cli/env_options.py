"""Env options from the command line: the flags ``cuav train policy`` / ``evaluate policy`` share, and the
target's options ``cuav demo`` shares with them."""

from __future__ import annotations

import argparse
import json
from typing import Any

GROUND_CAMERA_HELP = ("a ground pan-tilt camera beside the radar that slews to the cue: default (10 deg lens), wide "
                      "(20 deg) or perfect (no encoder error); sensor perception modes only")


OTHER_TARGETS_HELP = ("other intruders beside the target, each MODEL or MODEL:PAYLOAD (e.g. inspire mavic:hanging): "
                      "they fly the scenario's behaviour from their own starts and every sensor sees them; with "
                      "them, the pipeline is told which one is the target at the start")


def other_targets(values: list[str] | None, flag: str = "--other-targets") -> list[dict[str, str]] | None:
    """``flag``'s items (``MODEL`` or ``MODEL:PAYLOAD``) as ``EnvConfig.other_targets`` mappings."""
    if values is None:
        return None
    out = []
    for k, item in enumerate(values):
        model, _, payload = item.partition(":")
        if not model or (":" in item and not payload):
            raise ValueError(f"{flag}[{k}]: {item!r} is not allowed; expected MODEL or MODEL:PAYLOAD")
        out.append({"model": model, **({"payload": payload} if payload else {})})
    return out


def target_overrides(args: argparse.Namespace) -> dict[str, Any]:
    """The ``target`` options given by ``--target``, ``--payload``, ``--target-speed``, ``--flight-plan`` and
    ``--flight-plan-curve``."""
    given = [(name, getattr(args, flag, None)) for name, flag in (
        ("model", "target"), ("payload", "payload"), ("speed", "target_speed"), ("flight_plan", "flight_plan"),
        ("flight_plan_curve", "flight_plan_curve"))]
    return {name: value for name, value in given if value is not None}


def add_env_arguments(parser: argparse.ArgumentParser, scenario: bool, target: bool = True) -> None:
    """``--config`` and the env flags (``--scenario`` too with ``scenario``; the target's flags with ``target``)."""
    parser.add_argument("--config", default=None, help="YAML file of env options (read with yaml.safe_load)")
    if scenario:
        parser.add_argument("--scenario", default=None, help="scenario preset to train on (default chase)")
    parser.add_argument("--world", default=None, nargs="+", help="flat (default), blocks, landscape, citypark")
    parser.add_argument("--weather", default=None, nargs="+", help="sunny (default) rainy snowy foggy clear")
    parser.add_argument("--perception", default=None,
                        help="oracle (default, fastest), classical, learned or surrogate (the learned models' "
                             "measured errors, no networks)")
    parser.add_argument("--ground-camera", default=None, help=GROUND_CAMERA_HELP)
    parser.add_argument("--keep-clear", type=float, default=None, metavar="M",
                        help="the autopilot keeps this far (m) from every other drone the observer knows of (its "
                             "pipeline's other tracks; in a team also the other observers); default off")
    parser.add_argument("--designation-std", type=float, nargs=2, default=None, metavar=("M", "M_S"),
                        help="with other intruders: the operator's hand-off of the target is off by an error of "
                             "this σ per axis in position (m) and velocity (m/s), drawn once per episode; "
                             "default exact")
    if target:
        parser.add_argument("--target", default=None, help="target model (phantom, quadrotor, inspire, mavic, fpv)")
        parser.add_argument("--payload", default=None, help="none, attached or hanging")
        parser.add_argument("--target-speed", type=float, default=None,
                            help="the target's cruise speed (m/s, default 6)")
        parser.add_argument("--flight-plan", default=None, help="a flight_plan.txt: the target flies one of its curves")
        parser.add_argument("--flight-plan-curve", type=int, default=None, help="the curve id it flies (default 1)")
    parser.add_argument("--other-targets", default=None, nargs="+", metavar="MODEL[:PAYLOAD]", help=OTHER_TARGETS_HELP)


def env_options(args: argparse.Namespace) -> tuple[Any, dict[str, Any]]:
    """The checked :class:`~cuav_env.config.EnvConfig` from ``--config`` (YAML, safe-loaded) and the env
    flags, and those options as plain JSON-able data (every field with ``--config``, the flags alone without)."""
    from cuav_env.config import load_env_config

    names = ("world", "perception", "weather", "scenario", "ground_camera")
    overrides: dict[str, Any] = {name: getattr(args, name) for name in names if getattr(args, name, None)}
    if getattr(args, "keep_clear", None) is not None:
        overrides["keep_clear_m"] = args.keep_clear
    if getattr(args, "designation_std", None) is not None:
        overrides["designation_std"] = list(args.designation_std)
    target = target_overrides(args)
    if target:
        overrides["target"] = target
    others = other_targets(getattr(args, "other_targets", None))
    if others is not None:
        overrides["other_targets"] = others
    config = load_env_config(args.config, **overrides)  # every option checked now, before any work
    return config, json.loads(json.dumps(config.to_dict() if args.config else overrides))
