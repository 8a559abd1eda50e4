"""Combine distance regressors of one architecture (e.g. trained with different seeds) into one
ensemble checkpoint (README, distance; ``perception.distance.ensemble``).

    python scripts/combine_distance.py runs/perception_v13/distance_165k_64px_w64b4.pt \\
        runs/perception_v14/distance_165k_64px_w64b4_seed1.pt --out runs/perception_v14/distance.pt

The ensemble averages the members' log-range and aim, and adds their spread to the sigma. Its
meta keeps each member's training command, data and seed; the card of the combined file shows
this command.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from perception.checkpoints import save_distance_ensemble


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("members", type=Path, nargs="+", help="distance checkpoints of one architecture")
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    command = "python scripts/combine_distance.py " + " ".join(argv if argv is not None else sys.argv[1:])
    try:
        meta = save_distance_ensemble(args.members, args.out, command)
    except ValueError as err:
        ap.error(str(err))
    print(f"wrote {args.out}: an ensemble of {len(args.members)} regressors (seeds {meta['seed']}), "
          f"{args.out.stat().st_size / 1e6:.2f} MB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
