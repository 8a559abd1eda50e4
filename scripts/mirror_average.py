"""Would test-time mirror averaging help the distance regressor? Each test scene is ranged as it is
and mirrored left-right (``perception.evaluate.forward_distance(mirrored=True)``), and the two
log-ranges are averaged (the geometric mean of the two ranges), as the payload classifier's flip
averaging does with its probabilities.

    python scripts/mirror_average.py --weights runs/perception_v24/fm_ens_cal.pt \\
        --data runs/perception_v21/data_test_s2 runs/perception_v21/data_test_s6 --json runs/perception_v24/mirror.json

Prints and writes, per set and pooled over the sets at >= 12 px, the relative RMSE of the plain,
the mirrored and the averaged range, and how closely the two views' log errors go together (a
correlation near 1 leaves averaging little to remove).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from perception.checkpoints import load_distance
from perception.data import load_crops
from perception.evaluate import distance_metrics, forward_distance
from perception.learned import DEFAULT_DISTANCE

KEYS = ("rel_rmse_ge12px", "rel_rmse_lt12px", "rel_rmse_ge12px_20_100m", "rmse_m")


def compare(plain: np.ndarray, mirrored: np.ndarray, true: np.ndarray, width: np.ndarray, data) -> dict[str, Any]:
    """The figures of the plain, mirrored and averaged ranges (m) of one set."""
    averaged = np.sqrt(plain * mirrored)
    out: dict[str, Any] = {}
    for name, d in (("plain", plain), ("mirrored", mirrored), ("averaged", averaged)):
        m = distance_metrics(d, data)
        out[name] = {k: m[k] for k in KEYS}
        wide = width >= 12
        out[name]["sq_rel_error_sum_ge12px"] = float(np.sum((d[wide] / true[wide] - 1.0) ** 2))
    e_plain, e_mirror = np.log(plain / true), np.log(mirrored / true)
    out["log_error_correlation"] = {
        label: float(np.corrcoef(e_plain[m], e_mirror[m])[0, 1])
        if m.sum() > 2 and e_plain[m].std() > 0 and e_mirror[m].std() > 0 else None
        for label, m in (("ge12px", width >= 12), ("lt12px", width < 12))}
    out["n_ge12px"] = int((width >= 12).sum())
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", nargs="+", required=True, help="test dataset folders")
    ap.add_argument("--weights", default=str(DEFAULT_DISTANCE), help="distance checkpoint (default: shipped)")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--json", required=True)
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    try:
        net = load_distance(Path(args.weights))
    except ValueError as err:
        ap.error(str(err))
    sets: dict[str, Any] = {}
    for folder in tqdm(args.data, desc="test sets"):
        data = load_crops(Path(folder))
        plain, _, _ = forward_distance(net, data)
        mirrored, _, _ = forward_distance(net, data, mirrored=True)
        true = np.array([r["distance_m"] for r in data.rows], float)
        sets[folder] = compare(plain, mirrored, true, data.box_width(), data)
    n = sum(s["n_ge12px"] for s in sets.values())
    pooled = {name: float(np.sqrt(sum(s[name]["sq_rel_error_sum_ge12px"] for s in sets.values()) / n)) if n else None
              for name in ("plain", "mirrored", "averaged")}
    command = "python scripts/mirror_average.py " + " ".join(sys.argv[1:] if argv is None else argv)
    result = {"weights": args.weights, "sets": sets, "pooled_rel_rmse_ge12px": pooled, "command": command}
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
    for folder, s in sets.items():
        print(folder, "  ".join(f"{name} {s[name]['rel_rmse_ge12px']:.2%} / {s[name]['rel_rmse_lt12px']:.2%}"
                                for name in ("plain", "mirrored", "averaged")
                                if s[name]["rel_rmse_ge12px"] is not None and s[name]["rel_rmse_lt12px"] is not None),
              f"(>= / < 12 px; log-error correlation at >= 12 px {s['log_error_correlation']['ge12px']})")
    print("pooled at >= 12 px:", ", ".join(f"{k} {v:.2%}" for k, v in pooled.items() if v is not None))
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
