"""``cuav evaluate speed``: inference time per crop of the payload classifier and the distance regressor.

One CPU thread, the median of ``--rounds`` repeated measurements (each itself the median over
``--repeats`` calls), so that a shared machine stalling some of them moves the figure less; the
spread across rounds is reported beside it. The plain keys time the frozen graphs the env runs,
the ``_eager`` keys the eager modules, in the same run.
"""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path
from typing import Any

from cuav_cli.perception_eval_cmd import add_weights_arguments
from perception.validation import check_output


def measure_speed(payload_weights: Path, distance_weights: Path, rounds: int = 5, repeats: int = 200,
                  baseline_payload: Path | None = None) -> dict[str, Any]:
    """Median over ``rounds`` of :func:`perception.speed.inference_speed`, with each round's total.
    ``baseline_payload``: another classifier timed in the same rounds (its frozen graph, one crop),
    with the median of the per-round ratios, so that a comparison does not depend on the machine's load."""
    from perception.checkpoints import load_distance, load_payload
    from perception.speed import inference_speed, payload_ms_per_crop

    if isinstance(rounds, bool) or not isinstance(rounds, int) or rounds < 1:
        raise ValueError(f"rounds: {rounds!r} is not allowed; expected an integer >= 1")
    if isinstance(repeats, bool) or not isinstance(repeats, int) or not 5 <= repeats <= 100_000:
        raise ValueError(f"repeats: {repeats!r} is not allowed; expected an integer from 5 to 100000")
    payload, distance = load_payload(Path(payload_weights)), load_distance(Path(distance_weights))
    baseline = load_payload(Path(baseline_payload)) if baseline_payload is not None else None
    runs = []
    for _ in range(rounds):
        r = inference_speed(payload, distance, repeats=repeats)
        if baseline is not None:
            r["baseline_payload_ms_per_crop"] = payload_ms_per_crop(baseline, repeats, frozen=True)
            r["payload_speedup_vs_baseline"] = r["baseline_payload_ms_per_crop"] / r["payload_ms_per_crop"]
        runs.append(r)
    timed = [k for k in runs[0] if "_ms_per_crop" in k or k == "payload_speedup_vs_baseline"]
    out: dict[str, Any] = {k: statistics.median(r[k] for r in runs) for k in timed}
    out.update({"threads": runs[0]["threads"], "parameters": runs[0]["parameters"], "rounds": rounds,
                "repeats": repeats, "both_ms_per_crop_by_round": [r["both_ms_per_crop"] for r in runs],
                "payload_weights": str(payload_weights), "distance_weights": str(distance_weights)})
    if baseline is not None:
        out["baseline_payload_weights"] = str(baseline_payload)
        out["payload_speedup_vs_baseline_by_round"] = [r["payload_speedup_vs_baseline"] for r in runs]
    return out


def _cmd_speed(args: argparse.Namespace) -> int:
    from perception.learned import DEFAULT_DISTANCE, default_payload

    check_output("json", args.json, folder=False)
    result = measure_speed(Path(args.weights_payload or default_payload()),
                           Path(args.weights_distance or DEFAULT_DISTANCE), rounds=args.rounds, repeats=args.repeats,
                           baseline_payload=Path(args.baseline_payload) if args.baseline_payload else None)
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
    spread = result["both_ms_per_crop_by_round"]
    print(f"one CPU thread, median of {args.rounds} rounds: payload {result['payload_ms_per_crop']:.2f} ms + "
          f"distance {result['distance_ms_per_crop']:.2f} ms = {result['both_ms_per_crop']:.2f} ms per crop "
          f"(rounds {min(spread):.2f}-{max(spread):.2f} ms; target <= 5 ms); batched by 32: "
          f"{result['payload_ms_per_crop_batch32']:.2f} + {result['distance_ms_per_crop_batch32']:.2f} ms per crop")
    print(f"frozen graphs (what the env runs) against the eager modules in the same run: "
          f"{result['both_ms_per_crop']:.2f} against {result['both_ms_per_crop_eager']:.2f} ms per crop "
          f"({result['both_ms_per_crop_eager'] / result['both_ms_per_crop']:.2f}x)")
    if args.baseline_payload:
        ratios = result["payload_speedup_vs_baseline_by_round"]
        print(f"payload classifier against {args.baseline_payload} in the same rounds: "
              f"{result['payload_ms_per_crop']:.2f} against {result['baseline_payload_ms_per_crop']:.2f} ms per crop, "
              f"{result['payload_speedup_vs_baseline']:.2f}x faster (rounds {min(ratios):.2f}-{max(ratios):.2f}x)")
    print(f"wrote {args.json}")
    return 0


def add_evaluate_speed(evaluations: argparse._SubParsersAction) -> None:
    """``cuav evaluate speed`` (joins the ``evaluate`` sub-commands)."""
    ev = evaluations.add_parser("speed", help="inference ms per crop of the perception models on one CPU core")
    ev.add_argument("--json", required=True, help="write the figures here")
    add_weights_arguments(ev)
    ev.add_argument("--rounds", type=int, default=5, help="repeated measurements; the median is reported")
    ev.add_argument("--repeats", type=int, default=200, help="calls per measurement (median)")
    ev.add_argument("--baseline-payload", help="another payload classifier to time in the same rounds "
                                               "(e.g. the float one beside an int8 one), with the speed ratio")
    ev.set_defaults(func=_cmd_speed)
