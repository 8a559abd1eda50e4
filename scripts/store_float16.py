"""Rewrite a checkpoint with its float32 weights stored as float16 (half the file; README, weights).

    python scripts/store_float16.py runs/perception_v14/payload_large_165k.pt runs/perception_v14/payload.pt \
        --kind payload

The network still computes in float32: loading casts the stored weights back. The script
reports how far the float16 copy's outputs move on random inputs, so the cost is visible before
the copy is evaluated and shipped (evaluate the copy itself: that is the file users get).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch

from perception.checkpoints import KINDS, load_distance, load_payload, store_float16
from perception.distance.models import GEOMETRY_COLUMNS


def output_shift(src: Path, dst: Path, kind: str, n: int = 64, seed: int = 0) -> float:
    """Largest change of P(loaded) (payload) or of the relative range (distance) on ``n`` random crops."""
    torch.manual_seed(seed)
    if kind == "payload":
        a, b = load_payload(src), load_payload(dst)
        x = torch.rand(n, 3, a.cfg.input_size, a.cfg.input_size)
        with torch.no_grad():
            return float((a.prob_loaded(x) - b.prob_loaded(x)).abs().max())
    a, b = load_distance(src), load_distance(dst)  # type: ignore[assignment]
    x = torch.rand(n, 3, a.cfg.input_size, a.cfg.input_size)
    geom = torch.zeros(n, GEOMETRY_COLUMNS)
    geom[:, 0] = torch.linspace(2.0, 6.0, n)  # log(fx / w) for boxes 270 px ... 3 px wide
    geom[:, 1] = geom[:, 0] + 0.5
    with torch.no_grad():
        return float((a(x, geom)[0] - b(x, geom)[0]).abs().max())  # log-range: a relative change


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("src", type=Path)
    ap.add_argument("dst", type=Path)
    ap.add_argument("--kind", required=True, choices=[k for k in KINDS if k != "published_distance"])
    args = ap.parse_args(argv)
    try:
        store_float16(args.src, args.dst, args.kind)
    except ValueError as err:
        ap.error(str(err))
    shift = output_shift(args.src, args.dst, args.kind)
    what = "P(loaded)" if args.kind == "payload" else "log-range"
    print(f"wrote {args.dst}: {args.src.stat().st_size / 1e6:.2f} MB -> {args.dst.stat().st_size / 1e6:.2f} MB; "
          f"largest change of {what} on 64 random crops: {shift:.2e}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
