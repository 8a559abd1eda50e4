"""Dataset generation speed against the number of worker processes, measured in one run.

    python scripts/bench_dataset_workers.py --frames 1200 --seed 5 --workers 1 2 --rounds 2 \
        --json runs/bench_dataset_workers.json

Each round generates the same set (``--frames``, ``--seed``, 2-frame sequences) once per worker
count into a fresh temporary folder, in alternating order, and checks that every folder's
manifest is byte-identical to the first; the speed-up is the median over rounds of the ratio to
the one-worker time of the same round (the machine is shared, so ratios, not seconds, compare).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
from pathlib import Path

from cuav_env.dataset.config import DatasetConfig
from cuav_env.dataset.generator import generate


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=1200)
    ap.add_argument("--seed", type=int, default=5)
    ap.add_argument("--sequence-length", type=int, default=2)
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    if 1 not in args.workers:
        ap.error("--workers: must include 1 (the speed-ups are against one worker)")
    cfg = DatasetConfig.from_dict({"frames": args.frames, "seed": args.seed, "sequence_length": args.sequence_length})
    seconds: dict[int, list[float]] = {w: [] for w in args.workers}
    reference: bytes | None = None
    for r in range(args.rounds):
        order = args.workers if r % 2 == 0 else list(reversed(args.workers))
        for w in order:
            with tempfile.TemporaryDirectory() as tmp:
                summary = generate(cfg, Path(tmp), progress=False, workers=w)
                manifest = (Path(tmp) / "manifest.csv").read_bytes()
            if reference is None:
                reference = manifest
            elif manifest != reference:
                raise RuntimeError(f"workers {w}: the manifest differs from the first run's")
            seconds[w].append(summary["seconds"])
            print(f"round {r + 1} workers {w}: {summary['seconds']:.1f} s, {summary['frames_per_second']:.1f} frames/s",
                  flush=True)
    result = {
        "frames": args.frames, "seed": args.seed, "sequence_length": args.sequence_length, "rounds": args.rounds,
        "seconds": seconds,
        "speedup_vs_one_worker": {w: statistics.median(one / t for one, t in zip(seconds[1], seconds[w], strict=True))
                                  for w in args.workers},
        "manifests_identical": True,
        "command": " ".join(["python", "scripts/bench_dataset_workers.py", *(sys.argv[1:] if argv is None else argv)]),
    }
    print(json.dumps(result["speedup_vs_one_worker"]))
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
