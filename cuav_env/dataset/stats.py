"""The dataset-statistics figure: class counts, box sizes, box centres, distances."""

from __future__ import annotations

from collections import Counter
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from cuav_env.dataset.manifest import read_manifest  # noqa: E402


def dataset_stats(directory: Path) -> dict[str, Any]:
    """Counts and size/distance summaries of a generated dataset (JSON-ready)."""
    rows = read_manifest(directory)
    if not rows:
        raise ValueError(f"dataset: {str(directory)!r} has no samples")
    w = np.array([r["box_x1"] - r["box_x0"] for r in rows])
    d = np.array([r["distance_m"] for r in rows])
    return {
        "samples": len(rows),
        "sequences": len({r["sequence"] for r in rows}),
        "loaded_fraction": float(np.mean([r["loaded"] for r in rows])),
        "by_model": dict(Counter(r["model"] for r in rows)),
        "by_payload": dict(Counter(r["payload"] for r in rows)),
        "by_world": dict(Counter(r["world"] for r in rows)),
        "by_weather": dict(Counter(r["weather"] for r in rows)),
        "by_view": dict(Counter(r["view"] for r in rows)),
        "box_width_px": {"median": float(np.median(w)), "p5": float(np.percentile(w, 5)),
                         "p95": float(np.percentile(w, 95))},
        "distance_m": {"min": float(d.min()), "median": float(np.median(d)), "max": float(d.max())},
        "under_12px_fraction": float(np.mean(w < 12.0)),
    }


def plot_stats(directory: Path, path: Path) -> None:
    """Class counts per drone type, box width/height distributions, box centres in the
    frame and the distance histogram, in one PNG."""
    rows = read_manifest(directory)
    if not rows:
        raise ValueError(f"dataset: {str(directory)!r} has no samples")
    models = sorted({r["model"] for r in rows})
    kinds = ["none", "attached", "hanging"]
    counts = {k: [sum(1 for r in rows if r["model"] == m and r["payload"] == k) for m in models] for k in kinds}
    bw = np.array([r["box_x1"] - r["box_x0"] for r in rows])
    bh = np.array([r["box_y1"] - r["box_y0"] for r in rows])
    cx = np.array([(r["box_x0"] + r["box_x1"]) / 2 for r in rows])
    cy = np.array([(r["box_y0"] + r["box_y1"]) / 2 for r in rows])
    dist = np.array([r["distance_m"] for r in rows])
    width, height = rows[0]["image_width"], rows[0]["image_height"]

    fig, axes = plt.subplots(2, 2, figsize=(12, 8), constrained_layout=True)
    ax = axes[0, 0]
    bottom = np.zeros(len(models))
    for kind, color in zip(kinds, ("tab:blue", "tab:orange", "tab:red"), strict=True):
        ax.bar(models, counts[kind], bottom=bottom, label=kind, color=color)
        bottom += np.array(counts[kind])
    ax.set_ylabel("samples")
    ax.set_title(f"classes ({len(rows)} samples, {np.mean([r['loaded'] for r in rows]):.0%} loaded)")
    ax.legend(title="payload")
    ax = axes[0, 1]
    bins = np.logspace(0, np.log10(max(bw.max(), bh.max()) + 1), 40)
    ax.hist(bw, bins=bins, alpha=0.6, label="width")
    ax.hist(bh, bins=bins, alpha=0.6, label="height")
    ax.axvline(12, color="k", ls="--", lw=1, label="12 px")
    ax.set_xscale("log")
    ax.set_xlabel("box size (px, full resolution)")
    ax.set_title("box sizes")
    ax.legend()
    ax = axes[1, 0]
    hb = ax.hexbin(cx, cy, gridsize=30, extent=(0, width, 0, height), cmap="viridis", mincnt=1)
    ax.set_xlim(0, width)
    ax.set_ylim(height, 0)
    ax.set_aspect("equal")
    ax.set_title("box centres in the frame")
    fig.colorbar(hb, ax=ax, label="samples")
    ax = axes[1, 1]
    ax.hist(dist, bins=40, color="tab:green")
    ax.set_xlabel("distance (m)")
    ax.set_title("distance to the target")
    fig.savefig(path, dpi=100)
    plt.close(fig)
