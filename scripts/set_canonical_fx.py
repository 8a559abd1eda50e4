"""Record in a distance checkpoint the focal length of the camera its network was trained on
(``config["canonical_fx"]``; README, distance; ``perception.inputs.canonical_crop``).

    python scripts/set_canonical_fx.py runs/perception_v17/distance_165k_ft8_seed0.pt \\
        --data runs/perception_v10/data_train --out runs/perception_v17/distance_165k_ft8_seed0_cfx.pt

A crop from a camera with a longer focal length is then resampled to the training camera's pixels
per radian before the net sees it. ``cuav train distance`` records this itself when all its frames
are of one camera; this script is for checkpoints trained before it did. ``--data`` reads the fx
its frames share (a set the net was trained on); ``--fx`` gives it. The weights are unchanged.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from perception.checkpoints import save_with_canonical_fx
from perception.data import load_crops, shared_fx


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("weights", type=Path, help="distance checkpoint (one regressor or an ensemble)")
    source = ap.add_mutually_exclusive_group(required=True)
    source.add_argument("--data", type=Path, help="a dataset folder of the training camera: the fx its frames share")
    source.add_argument("--fx", type=float, help="the training camera's focal length in pixels")
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    command = "python scripts/set_canonical_fx.py " + " ".join(argv if argv is not None else sys.argv[1:])
    fx = args.fx
    if args.data is not None:
        fx = shared_fx(load_crops(args.data).rows)
        if fx is None:
            ap.error(f"data: {str(args.data)!r} holds frames of more than one focal length (or none); give --fx")
    try:
        save_with_canonical_fx(args.weights, args.out, fx, {"command": command,
                                                             **({"data": str(args.data)} if args.data else {})})
    except ValueError as err:
        ap.error(str(err))
    print(f"wrote {args.out}: canonical_fx {fx:.1f} px")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
