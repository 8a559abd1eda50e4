"""Figures of the tracking evaluation (:func:`write_figures`)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from cuav_env.evaluation.tracking.episode import EpisodeRecord
from cuav_env.evaluation.tracking.metrics import range_az_el


def write_figures(result: dict[str, Any], records: Sequence[EpisodeRecord], out: Path) -> list[str]:
    """``tracking_time_series.png``, ``error_vs_distance.png``, ``camera_radar_fused.png`` into ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    files = []
    rec = next((r for r in records if r.pattern == "approach_retreat"), records[0] if records else None)
    if rec is not None:
        fig, axes = plt.subplots(3, 1, figsize=(11, 8.5), sharex=True, constrained_layout=True)
        r0, a0, e0 = range_az_el(rec.true_rel)
        labels = (("range (m)", 0, 1.0), ("azimuth (deg)", 1, math.degrees(1)), ("elevation (deg)", 2, math.degrees(1)))
        for ax, (label, i, k) in zip(axes, labels, strict=True):
            ax.plot(rec.t, (r0, a0, e0)[i] * k, color="k", lw=1.4, label="true")
            if len(rec.raw):
                ax.plot(rec.raw_t, range_az_el(rec.raw_rel)[i] * k, ".", color="tab:orange", ms=2, alpha=0.5,
                        label="raw camera")
            for v, color in (("fused", "tab:blue"), ("radar_only", "tab:green"), ("camera_only", "tab:red")):
                rel = rec.est_rel[v]
                ok = np.all(np.isfinite(rel), axis=1)
                vals = np.full(len(rel), np.nan)
                if ok.any():
                    vals[ok] = range_az_el(rel[ok])[i] * k
                ax.plot(rec.t, vals, color=color, lw=1.0 if v == "fused" else 0.7,
                        alpha=1.0 if v == "fused" else 0.7, label=f"tracked ({v.replace('_', ' ')})")
            ax.set_ylabel(label)
            ax.grid(alpha=0.3)
        axes[0].legend(fontsize=8, ncol=5, loc="upper left")
        axes[-1].set_xlabel("time (s)")
        axes[0].set_title(f"{rec.pattern}, {rec.navigation} navigation, seed {rec.seed}: estimated vs true "
                          "(world frame, as seen from the observer)")
        fig.savefig(out / "tracking_time_series.png", dpi=110)
        plt.close(fig)
        files.append("tracking_time_series.png")

    rows = [r for r in result["by_hover_distance"] if r["range_raw"]["n"]]
    if rows:
        d = [r["distance_m"] for r in rows]
        fig, axes = plt.subplots(1, 3, figsize=(14, 4.2), constrained_layout=True)
        for key, name, color in (("range_raw", "raw", "tab:orange"), ("range_tracked", "tracked", "tab:blue")):
            axes[0].errorbar(d, [r[key]["mean_error"] for r in rows], yerr=[r[key]["std"] or 0 for r in rows],
                             fmt="o-", color=color, capsize=3, label=f"{name}: mean ± std")
            axes[0].plot(d, [r[key]["rmse"] for r in rows], "s--", color=color, label=f"{name}: RMSE")
        axes[0].axhline(0, color="k", lw=0.6)
        axes[0].set_xlabel("hover distance (m)")
        axes[0].set_ylabel("range error (m)")
        axes[0].legend(fontsize=8)
        for ax, key in ((axes[1], "azimuth_rmse_deg"), (axes[2], "elevation_rmse_deg")):
            for kind, color in (("raw", "tab:orange"), ("tracked", "tab:blue")):
                ax.plot(d, [r[key][kind] for r in rows], "o-", color=color, label=kind)
            ax.set_xlabel("hover distance (m)")
            ax.set_ylabel(key.replace("_rmse_deg", " RMSE (deg)"))
            ax.legend(fontsize=8)
        for ax in axes:
            ax.grid(alpha=0.3)
        fig.suptitle(f"error vs distance (approach/retreat hovers, {result['navigation']} navigation, "
                     f"{result.get('distance_model', 'classical')} range)")
        fig.savefig(out / "error_vs_distance.png", dpi=110)
        plt.close(fig)
        files.append("error_vs_distance.png")

    fig, axes = plt.subplots(1, 2, figsize=(14, 4.5), constrained_layout=True)
    pats = list(result["by_pattern"])
    width = 0.25
    for j, (v, color) in enumerate((("camera_only", "tab:red"), ("radar_only", "tab:green"), ("fused", "tab:blue"))):
        vals = [result["by_pattern"][p]["variants_on_common_steps"][v]["position_rmse_m"] or 0.0 for p in pats]
        axes[0].bar(np.arange(len(pats)) + (j - 1) * width, vals, width, color=color, label=v.replace("_", " "))
    axes[0].set_xticks(np.arange(len(pats)), pats, rotation=15)
    axes[0].set_ylabel("3D position RMSE (m)")
    axes[0].legend(fontsize=8)
    axes[0].grid(alpha=0.3, axis="y")
    if rec is not None:
        for v, color in (("camera_only", "tab:red"), ("radar_only", "tab:green"), ("fused", "tab:blue")):
            err = np.linalg.norm(rec.est[v] - rec.target, axis=1)
            axes[1].plot(rec.t, err, color=color, lw=0.9, label=v.replace("_", " "))
        if len(rec.raw):
            axes[1].plot(rec.raw_t, np.linalg.norm(rec.raw - rec.raw_target, axis=1), ".", color="tab:orange",
                         ms=1.5, alpha=0.4, label="raw camera")
        axes[1].set_yscale("log")
        axes[1].set_xlabel("time (s)")
        axes[1].set_ylabel("3D position error (m)")
        axes[1].set_title(f"{rec.pattern}, seed {rec.seed}")
        axes[1].legend(fontsize=8)
        axes[1].grid(alpha=0.3)
    fig.suptitle("camera only vs radar only vs fused")
    fig.savefig(out / "camera_radar_fused.png", dpi=110)
    plt.close(fig)
    files.append("camera_radar_fused.png")
    return files
