"""Write the members of a distance-ensemble checkpoint as single regressors (the inverse of
``scripts/combine_distance.py``), e.g. to fine-tune the shipped regressor's members:

    python scripts/split_distance.py perception/weights/distance.pt --out-dir runs/members
    cuav train distance --data DIR --init runs/members/member_0.pt ...   # the same architecture options

Each member keeps its own training command, data and seed in its meta, and the ensemble's
training camera (canonical_fx); not the ensemble's sigma scale, which was fitted to the combined
sigma (combine the fine-tuned members, then calibrate the ensemble again).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from perception.checkpoints import save_distance_member


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("ensemble", type=Path, help="a distance checkpoint written by scripts/combine_distance.py")
    ap.add_argument("--out-dir", type=Path, required=True, help="writes member_0.pt, member_1.pt, ... here")
    args = ap.parse_args(argv)
    command = "python scripts/split_distance.py " + " ".join(argv if argv is not None else sys.argv[1:])
    try:
        count, i = 1, 0
        while i < count:  # member 0 first: its error names a file that is not an ensemble
            out = args.out_dir / f"member_{i}.pt"
            meta = save_distance_member(args.ensemble, i, out, command)
            count = meta["split_from"]["of"]
            print(f"wrote {out}: member {i} of {count} (seed {meta.get('seed')})")
            i += 1
    except ValueError as err:
        ap.error(str(err))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
