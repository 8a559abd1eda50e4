"""``cuav evaluate tracking``: the tracking evaluation (logic in :mod:`cuav_env.evaluation.tracking`).

The chase pattern is flown by :class:`policies.scripted.PurePursuit` from the estimated
observation (the env package may not import policies, so the policy is plugged in here).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from perception.validation import check_number, check_output

NAVIGATIONS = ("consumer", "ideal", "rtk")


def _fmt(x: float | None, spec: str = ".2f") -> str:
    return "n/a" if x is None else format(x, spec)


def print_summary(result: dict[str, Any]) -> None:
    """The headline numbers, the hover-distance table and the targets, as text."""
    pos, rng = result["position_rmse_m"], result["range_rmse_m"]
    print(f"tracking evaluation ({result['distance_model']} range, {result['navigation']} navigation, "
          f"{result['episodes_per_pattern']} episode(s) x {', '.join(result['patterns'])})")
    print(f"  azimuth RMSE   tracked {_fmt(result['azimuth_rmse_deg'], '.3f')} deg   "
          f"raw {_fmt(result['raw_azimuth_rmse_deg'], '.3f')} deg")
    print(f"  elevation RMSE tracked {_fmt(result['elevation_rmse_deg'], '.3f')} deg   "
          f"raw {_fmt(result['raw_elevation_rmse_deg'], '.3f')} deg")
    print(f"  range RMSE     tracked {_fmt(rng['tracked'])} m   raw {_fmt(rng['raw'])} m")
    print(f"  3D RMSE        tracked {_fmt(pos['tracked'])} m   raw {_fmt(pos['raw'])} m   "
          f"(common steps: camera only {_fmt(pos['camera_only'])}, radar only {_fmt(pos['radar_only'])}, "
          f"fused {_fmt(pos['fused'])})")
    nees = result["position_nees"].get("fused")
    if nees:
        print(f"  NEES (fused)   median {nees['median']:.2f}, {nees['within_95']:.3f} of steps below 7.81 "
              "(consistent: 2.37, 0.950)")
    for nav, r in result["by_navigation"].items():
        n = r.get("position_nees") or {}
        print(f"  [{nav:8s}] az {_fmt(r['azimuth_rmse_deg'], '.3f')} deg, el {_fmt(r['elevation_rmse_deg'], '.3f')} "
              f"deg, range {_fmt(r['range_rmse_m']['tracked'])} m, 3D {_fmt(r['position_rmse_m']['tracked'])} m, "
              f"NEES median {_fmt(n.get('median'))}")
    print("  hover distance | raw range: mean err, std, RMSE (m) | tracked range: mean err, std, RMSE (m)")
    for row in result["by_hover_distance"]:
        a, b = row["range_raw"], row["range_tracked"]
        print(f"  {row['distance_m']:6.0f} m       | {_fmt(a['mean_error']):>7s} {_fmt(a['std']):>6s} "
              f"{_fmt(a['rmse']):>6s}            | {_fmt(b['mean_error']):>7s} {_fmt(b['std']):>6s} "
              f"{_fmt(b['rmse']):>6s}")
    for name, t in result["targets"].items():
        print(f"  target {'MET   ' if t['met'] else 'MISSED'} {name}: {_fmt(t['value'], '.3f')} "
              f"(limit {_fmt(t['limit'], '.3f')})")
    print(f"  env speed (sensors + pipeline): {_fmt(result['env_steps_per_s'], '.0f')} steps/s")


def _overrides(args: argparse.Namespace) -> dict[str, Any] | None:
    """The PerceptionConfig fields the command line changes (None: the pipeline's defaults)."""
    over: dict[str, Any] = {}
    if args.motion != "imm":
        over["motion"] = args.motion
    if args.accel_std is not None:
        if not args.accel_std > 0:
            raise ValueError(f"--accel-std: {args.accel_std!r} is not allowed; expected a number > 0 (m/s²)")
        over["accel_std"] = args.accel_std
    if args.range_error == "correlated":
        if args.distance != "learned":
            raise ValueError("--range-error: 'correlated' is not allowed with --distance classical; the correlation "
                             "is the learned range's, fitted in perception/weights/surrogate.json")
        from cuav_env.estimators import range_error_booking
        from cuav_env.surrogate import DEFAULT_ERROR_MODEL
        from perception.surrogate import ErrorModel

        over.update(range_error_booking(ErrorModel.load(DEFAULT_ERROR_MODEL)))  # pooled over drone types
    if args.radar_range_priority is not None:
        if not args.radar_range_priority >= 1:
            raise ValueError(f"--radar-range-priority: {args.radar_range_priority!r} is not allowed; expected a "
                             "number >= 1")
        over["radar_range_priority"] = args.radar_range_priority
    return over or None


def _cmd_tracking(args: argparse.Namespace) -> int:
    from cuav_env.evaluation.tracking import PATTERNS, evaluate_tracking, write_figures
    from cuav_env.recording import write_json
    from policies.scripted import PurePursuit

    check_number("seed", args.seed, ge=0, integer=True)
    if args.distance == "classical" and args.weights_distance:
        raise ValueError(f"--weights-distance: {args.weights_distance!r} given with --distance classical, which uses "
                         "no weights; leave one out")
    if args.seconds is not None:
        check_number("seconds", args.seconds, gt=0.0, le=3600.0)
    check_output("json", args.json, folder=False)
    check_output("out", args.out, folder=True)
    patterns = tuple(p.strip() for p in args.patterns.split(",") if p.strip()) if args.patterns else PATTERNS
    compare = () if args.no_compare else tuple(n for n in ("ideal",) if n != args.navigation)
    result, records = evaluate_tracking(seed=args.seed, episodes=args.episodes, navigation=args.navigation,
                                        compare_navigation=compare, patterns=patterns, chase_policy=PurePursuit(),
                                        seconds=args.seconds, distance=args.distance,
                                        distance_weights=args.weights_distance,
                                        perception=_overrides(args))
    out = Path(args.out)
    result["figures"] = [str(out / f) for f in write_figures(result, records[args.navigation], out)]
    path = Path(args.json)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_json(path, result)
    print_summary(result)
    print(f"wrote {path} and {len(result['figures'])} figures to {out}")
    return 0


def add_evaluate_parser(sub: argparse._SubParsersAction) -> argparse._SubParsersAction:
    """``cuav evaluate tracking ...``; returns the ``evaluate`` sub-commands so others (perception) can join."""
    ev = sub.add_parser("evaluate", help="evaluations: tracking, perception, speed, policy")
    what = ev.add_subparsers(dest="evaluation", required=True)
    tr = what.add_parser("tracking", help="raw vs tracked range/azimuth/elevation/3D on the flight-test patterns "
                                          "and a chase; camera vs radar vs fused; JSON + PNGs")
    tr.add_argument("--json", required=True, help="write the results here")
    tr.add_argument("--out", default="runs/evaluate_tracking", help="folder for the figures")
    tr.add_argument("--seed", type=int, default=0)
    tr.add_argument("--navigation", default="consumer", choices=NAVIGATIONS, help="navigation preset (headline)")
    tr.add_argument("--episodes", type=int, default=3, help="episodes per pattern and navigation (default 3)")
    tr.add_argument("--patterns", default=None,
                    help="comma-separated subset of approach_retreat,up_down,left_right,turn_in_place,chase")
    tr.add_argument("--seconds", type=float, default=None, help="cut every episode to this length (quick runs)")
    tr.add_argument("--distance", default="learned", choices=("learned", "classical"),
                    help="camera range: the learned regressor (default) or the classical focal-length method")
    tr.add_argument("--weights-distance", default=None, help="distance regressor checkpoint (default: shipped)")
    tr.add_argument("--no-compare", action="store_true", help="skip the ideal-navigation comparison")
    tr.add_argument("--motion", default="imm", choices=("cv", "imm"),
                    help="the tracker's motion model: the constant-velocity + hover IMM (default) or constant velocity")
    tr.add_argument("--accel-std", type=float, default=None,
                    help="the tracker's white-noise acceleration σ (m/s²; default: PerceptionConfig.accel_std)")
    tr.add_argument("--range-error", default="white", choices=("white", "correlated"),
                    help="how the tracker books the learned range's error: fresh every frame (default) or with the "
                         "share that persists over frames as a consider state per track (the shipped error "
                         "model's fit)")
    tr.add_argument("--radar-range-priority", type=float, default=None,
                    help="factor on the camera range σ of a radar-supported track (default: "
                         "PerceptionConfig.radar_range_priority, 3)")
    tr.set_defaults(func=_cmd_tracking)
    return what

