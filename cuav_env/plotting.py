"""Figures people look at: episode trajectories and range/angles over time (PNG)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from cuav_env.recording import EpisodeLog  # noqa: E402


def plot_episode(log: EpisodeLog, path: Path, standoff: tuple[float, float], title: str = "") -> None:
    """Top view of the paths (other intruders' too), altitude, range (with the stand-off band) and camera
    angles."""
    t = log.column("t")
    ox, oy, oz = log.column("obs_x"), log.column("obs_y"), log.column("obs_z")
    tx, ty, tz = log.column("tgt_x"), log.column("tgt_y"), log.column("tgt_z")
    d = log.column("distance")
    in_view = log.column("in_view") > 0.5
    fig = plt.figure(figsize=(13, 7.5), constrained_layout=True)
    grid = fig.add_gridspec(3, 2, width_ratios=[1.15, 1])
    ax = fig.add_subplot(grid[:, 0])
    ax.plot(tx, ty, color="tab:red", lw=1.6, label="target")
    ex, ey, ez = log.column("est_x"), log.column("est_y"), log.column("est_z")
    tracked = log.column("est_has_track") > 0.5
    estimated = tracked.any() and not np.allclose(np.nan_to_num(ex[tracked]), tx[tracked])  # not the oracle
    if estimated:
        ax.plot(ex, ey, color="tab:purple", lw=0.9, ls="--", label="target, as estimated")
    for k, path_k in enumerate(log.other_paths):
        xy = np.asarray(path_k)
        ax.plot(xy[:, 0], xy[:, 1], color="goldenrod", lw=1.0, alpha=0.8, label="other intruders" if k == 0 else None)
        ax.scatter(xy[-1:, 0], xy[-1:, 1], color="goldenrod", marker="s", s=20, zorder=3)
    ax.plot(ox, oy, color="tab:blue", lw=1.6, label="observer")
    for k in range(0, len(t), max(1, len(t) // 12)):  # sight lines at regular times
        ax.plot([ox[k], tx[k]], [oy[k], ty[k]], color="0.6", lw=0.6, ls=":")
    ax.scatter([ox[0], tx[0]], [oy[0], ty[0]], c=["tab:blue", "tab:red"], marker="o", s=40, zorder=3, label="start")
    ax.scatter([ox[-1], tx[-1]], [oy[-1], ty[-1]], c=["tab:blue", "tab:red"], marker="s", s=40, zorder=3,
               label="end")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    ax.set_title(title or "top view (dotted: line of sight)")

    ax = fig.add_subplot(grid[0, 1])
    ax.plot(t, oz, color="tab:blue", label="observer")
    ax.plot(t, tz, color="tab:red", label="target")
    ax.set_ylabel("altitude (m)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)

    ax = fig.add_subplot(grid[1, 1], sharex=ax)
    ax.axhspan(*standoff, color="tab:green", alpha=0.15, label="stand-off band")
    ax.plot(t, d, color="k", lw=1.2, label="range")
    if estimated:
        est_range = np.sqrt((ex - ox) ** 2 + (ey - oy) ** 2 + (ez - oz) ** 2)
        ax.plot(t, est_range, color="tab:purple", lw=0.9, ls="--", label="estimated range")
    ax.plot(t[~in_view], d[~in_view], "x", color="tab:orange", ms=3, label="not in view")
    ax.set_ylabel("range (m)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)

    ax = fig.add_subplot(grid[2, 1], sharex=ax)
    ax.plot(t, log.column("azimuth_deg"), label="azimuth")
    ax.plot(t, log.column("elevation_deg"), label="elevation")
    ax.set_ylabel("camera angle (deg)")
    ax.set_xlabel("time (s)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)

