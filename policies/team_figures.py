"""One team episode as a PNG: every pair's paths seen from above, and each observer's range to its target."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from cuav_env.recording import EpisodeLog  # noqa: E402


def plot_team_episode(logs: Mapping[str, EpisodeLog], path: Path, standoff: tuple[float, float],
                      title: str = "") -> None:
    """Left: each pair in its own colour, the observer's path (solid, a dot at its start), the target's
    (dashed) and the observer's belief of it (dots, on tracked steps); a red x where an observer crashed.
    Right: each observer's true range to its target, the stand-off band shaded."""
    fig, (top, rng) = plt.subplots(1, 2, figsize=(15, 6.5), constrained_layout=True)
    colours = plt.get_cmap("tab10")
    for k, (agent, log) in enumerate(logs.items()):
        a = log.array()
        if len(a) == 0:
            continue
        col = {name: a[:, i] for i, name in enumerate(("t", "ox", "oy", "oz", "tx", "ty", "tz", "d"))}
        c = colours(k)
        top.plot(col["ox"], col["oy"], "-", color=c, lw=1.6, label=f"{agent}{' (crashed)' if log.crash else ''}")
        top.plot(col["ox"][0], col["oy"][0], "o", color=c, ms=6)
        top.plot(col["tx"], col["ty"], "--", color=c, lw=1.2, label="its target")
        tracked = log.column("est_has_track") > 0
        top.plot(log.column("est_x")[tracked], log.column("est_y")[tracked], ".", color=c, ms=1.5, alpha=0.5)
        if log.crash:
            top.plot(col["ox"][-1], col["oy"][-1], "x", color="red", ms=10, mew=2)
        rng.plot(col["t"], col["d"], color=c, lw=1.4, label=agent)
    top.set_aspect("equal", adjustable="datalim")
    top.set_xlabel("east (m)")
    top.set_ylabel("north (m)")
    top.set_title("paths from above: observer (solid, dot at its start), target (dashed), belief (dots)")
    top.legend(fontsize=8, ncols=2)
    top.grid(alpha=0.3)
    rng.axhspan(*standoff, color="green", alpha=0.12, label="stand-off band")
    rng.set_xlabel("time (s)")
    rng.set_ylabel("range to its own target (m)")
    rng.set_title("each observer's range to its target")
    rng.legend(fontsize=8)
    rng.grid(alpha=0.3)
    ymax = max([standoff[1] * 1.5, *(float(np.nanmax(log.column("distance"))) for log in logs.values() if log.rows)])
    rng.set_ylim(0.0, ymax * 1.05)
    if title:
        fig.suptitle(title)
    fig.savefig(path, dpi=110)
    plt.close(fig)
