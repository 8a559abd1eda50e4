"""Speed benchmark: env steps/s vs the bare PyBullet loop (same run), flight quality.

    python scripts/benchmark.py --json runs/benchmark.json     # same as: cuav benchmark --json ...
"""

import sys

from cuav_cli.main import main

if __name__ == "__main__":
    sys.exit(main(["benchmark", *sys.argv[1:]]))
