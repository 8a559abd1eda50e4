"""Switch test-time flip averaging on (or off) in a payload checkpoint (``config["flip_average"]``).

    python scripts/set_flip_average.py runs/perception_v20/payload_qat_x86.pt \\
        --out runs/perception_v20/payload_qat_x86_flip.pt

With it on, the classifier's probabilities are the mean over the crop and its left-right mirror
image, computed as one batch of two (``PayloadNet.probabilities``). Training is unchanged (it
already flips crops at random); so are the weights. ``--off`` switches it off.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from perception.checkpoints import save_with_flip_average


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("weights", type=Path, help="payload checkpoint")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--off", action="store_true", help="switch flip averaging off instead")
    args = ap.parse_args(argv)
    command = "python scripts/set_flip_average.py " + " ".join(argv if argv is not None else sys.argv[1:])
    try:
        save_with_flip_average(args.weights, args.out, not args.off, {"command": command})
    except ValueError as err:
        ap.error(str(err))
    print(f"wrote {args.out}: flip_average {'off' if args.off else 'on'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
