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

from cuav_cli.perception_cmd import add_weights_arguments


def measure_speed(payload_weights: Path, distance_weights: Path, rounds: int = 5, repeats: int = 200
                  ) -> dict[str, Any]:
    """Median over ``rounds`` of :func:`perception.speed.inference_speed`, with each round's total."""
    from perception.checkpoints import load_distance, load_payload
    from perception.speed import inference_speed

    if isinstance(rounds, bool) or not isinstance(rounds, int) or rounds < 1:
        raise ValueError(f"rounds: {rounds!r} is not allowed; expected an integer >= 1")
    if isinstance(repeats, bool) or not isinstance(repeats, int) or repeats < 5:
        raise ValueError(f"repeats: {repeats!r} is not allowed; expected an integer >= 5")
    payload, distance = load_payload(Path(payload_weights)), load_distance(Path(distance_weights))
    runs = [inference_speed(payload, distance, repeats=repeats) for _ in range(rounds)]
    timed = [k for k in runs[0] if "_ms_per_crop" in k]
    out: dict[str, Any] = {k: statistics.median(r[k] for r in runs) for k in timed}
    out.update({"threads": runs[0]["threads"], "parameters": runs[0]["parameters"], "rounds": rounds,
                "repeats": repeats, "both_ms_per_crop_by_round": [r["both_ms_per_crop"] for r in runs],
                "payload_weights": str(payload_weights), "distance_weights": str(distance_weights)})
    return out


def _cmd_speed(args: argparse.Namespace) -> int:
    from perception.learned import DEFAULT_DISTANCE, DEFAULT_PAYLOAD

    result = measure_speed(Path(args.weights_payload or DEFAULT_PAYLOAD),
                           Path(args.weights_distance or DEFAULT_DISTANCE), rounds=args.rounds, repeats=args.repeats)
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
    print(f"wrote {args.json}")
    return 0


def add_evaluate_speed(evaluations: argparse._SubParsersAction) -> None:
    """``cuav evaluate speed`` (joins the ``evaluate`` sub-commands)."""
    ev = evaluations.add_parser("speed", help="inference ms per crop of the perception models on one CPU core")
    ev.add_argument("--json", required=True, help="write the figures here")
    add_weights_arguments(ev)
    ev.add_argument("--rounds", type=int, default=5, help="repeated measurements; the median is reported")
    ev.add_argument("--repeats", type=int, default=200, help="calls per measurement (median)")
    ev.set_defaults(func=_cmd_speed)
