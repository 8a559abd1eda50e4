"""Per-crop latency of payload backbones, eager against frozen, one CPU core (README, speed).

    python scripts/payload_backbone_speed.py --backbones mobilenet_v3_small mobilenet_v3_large \\
        efficientnet_b0 resnet18 --rounds 3 --json runs/perception_v14/backbone_speed.json

Untrained networks at ``--size`` px (the weights do not change the cost), each timed as the eager
module and as its frozen graph (``perception.frozen``), in interleaved rounds (each the median
of ``--repeats`` calls) so that a busy spell of the shared host hits every one of them; each
figure is the median of its rounds, and the frozen/eager ratio is taken within each round.
"""

from __future__ import annotations

import argparse

import numpy as np

from cuav_env.recording import write_json
from perception.payload.models import BACKBONES, ClassifierConfig, PayloadNet
from perception.speed import payload_ms_per_crop
from perception.validation import ConfigError


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--backbones", nargs="+", default=["mobilenet_v3_small", "mobilenet_v3_large"])
    ap.add_argument("--size", type=int, default=64)
    ap.add_argument("--classes", type=int, default=3, choices=(2, 3))
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--repeats", type=int, default=200)
    ap.add_argument("--json", help="write the results here")
    args = ap.parse_args(argv)
    if args.rounds < 1 or args.repeats < 1:
        ap.error(f"--rounds {args.rounds} / --repeats {args.repeats}: both must be at least 1")
    try:
        nets = {b: PayloadNet(ClassifierConfig(backbone=b, input_size=args.size, num_classes=args.classes)).eval()
                for b in args.backbones}
    except ConfigError as err:
        ap.error(f"--backbones / --size: {err} (backbones: {', '.join(BACKBONES)})")
    rounds = [{b: {"eager": payload_ms_per_crop(net, args.repeats),
                   "frozen": payload_ms_per_crop(net, args.repeats, frozen=True)} for b, net in nets.items()}
              for _ in range(args.rounds)]
    result = {"size": args.size, "classes": args.classes, "threads": 1, "rounds": rounds, "by_backbone": {}}
    for b, net in nets.items():
        eager, frozen = (np.array([r[b][k] for r in rounds]) for k in ("eager", "frozen"))
        row = {"eager_ms_per_crop": float(np.median(eager)), "frozen_ms_per_crop": float(np.median(frozen)),
               "eager_over_frozen": float(np.median(eager / frozen)),
               "parameters": sum(p.numel() for p in net.parameters())}
        result["by_backbone"][b] = row
        print(f"{b:20s} eager {row['eager_ms_per_crop']:.2f} ms, frozen {row['frozen_ms_per_crop']:.2f} ms per crop "
              f"({row['eager_over_frozen']:.2f}x; {row['parameters'] / 1e6:.1f} M parameters)")
    if args.json:
        write_json(args.json, result)
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
