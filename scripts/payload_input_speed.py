"""Per-crop latency of the payload classifier at several input sizes, one CPU core (README, speed).

    python scripts/payload_input_speed.py --sizes 64 80 96 128 --rounds 5 --json runs/payload_input_speed.json

Untrained networks of the shipped architecture (the weights do not change the cost). The sizes are
timed in interleaved rounds (each the median of ``--repeats`` calls, ``perception.speed``) so that a
busy spell of the shared host hits all of them; each size's figure is the median of its rounds,
with the ratio to the first size measured in the same rounds.
"""

from __future__ import annotations

import argparse

import numpy as np

from cuav_env.recording import write_json
from perception.payload.models import ClassifierConfig, PayloadNet
from perception.speed import payload_ms_per_crop
from perception.validation import ConfigError


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", type=int, nargs="+", default=[64, 80, 96, 128])
    ap.add_argument("--backbone", default="mobilenet_v3_small")
    ap.add_argument("--classes", type=int, default=3, choices=(2, 3))
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--repeats", type=int, default=200)
    ap.add_argument("--json", help="write the results here")
    args = ap.parse_args(argv)
    if args.rounds < 1 or args.repeats < 1:
        ap.error(f"--rounds {args.rounds} / --repeats {args.repeats}: both must be at least 1")
    try:
        nets = {s: PayloadNet(ClassifierConfig(backbone=args.backbone, input_size=s, num_classes=args.classes)).eval()
                for s in args.sizes}
    except ConfigError as err:
        ap.error(f"--sizes / --backbone: {err}")
    rounds = [{s: payload_ms_per_crop(net, args.repeats) for s, net in nets.items()} for _ in range(args.rounds)]
    first = args.sizes[0]
    result = {"backbone": args.backbone, "threads": 1, "rounds": rounds, "by_size": {}}
    for s in args.sizes:
        ms = np.array([r[s] for r in rounds])
        ratio = np.array([r[s] / r[first] for r in rounds])
        result["by_size"][str(s)] = {"ms_per_crop": float(np.median(ms)), "min": float(ms.min()),
                                     "max": float(ms.max()), f"ratio_to_{first}px": float(np.median(ratio))}
        print(f"{s:4d} px: {np.median(ms):.2f} ms per crop (rounds {ms.min():.2f}-{ms.max():.2f}), "
              f"{np.median(ratio):.2f}x the {first} px input")
    if args.json:
        write_json(args.json, result)
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
