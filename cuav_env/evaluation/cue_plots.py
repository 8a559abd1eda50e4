"""The cue study as a PNG (``scripts/ground_camera_cue.py``)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import matplotlib
import matplotlib.ticker

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def plot_cue_study(result: Mapping[str, Any], path: Path) -> None:
    """Four panels: the belief's error per world (radar alone vs with the ground camera), each pair's
    errors against each other, the payload decision from the ground per drone type and payload, and
    when that decision came."""
    rows = result["episodes"]
    alone = [r for r in rows if r["ground_camera"] is None]
    cam = [r for r in rows if r["ground_camera"] is not None]
    fig, axes = plt.subplots(2, 2, figsize=(13, 9), constrained_layout=True)

    ax = axes[0, 0]
    worlds = sorted({r["world"] for r in rows})
    x = np.arange(len(worlds))
    for j, (arm, label, colour) in enumerate(((alone, "radar alone", "tab:green"),
                                              (cam, "radar + ground camera", "tab:blue"))):
        for k, (key, hatch) in enumerate((("horizontal_rmse_m", ""), ("vertical_rmse_m", "//"))):
            med = [np.nanmedian([r[key] if r[key] is not None else np.nan for r in arm if r["world"] == w])
                   for w in worlds]
            ax.bar(x + (2 * j + k - 1.5) * 0.2, med, 0.2, color=colour, hatch=hatch, alpha=0.85,
                   label=f"{label}, {'horizontal' if k == 0 else 'vertical'}")
    ax.set_xticks(x, worlds)
    ax.set_ylabel("belief error RMSE per episode, median (m)")
    ax.set_title("the cue before the observer sees anything")
    ax.set_ylim(0, ax.get_ylim()[1] * 1.35)  # room for the legend above the bars
    ax.legend(fontsize=8, ncols=2, loc="upper center")

    ax = axes[0, 1]
    pairs = {(r["seed"]): r for r in alone}
    xs, ys = [], []
    for r in cam:
        a = pairs.get(r["seed"])
        if a is not None and a["error_rmse_m"] is not None and r["error_rmse_m"] is not None:
            xs.append(a["error_rmse_m"])
            ys.append(r["error_rmse_m"])
    ax.scatter(xs, ys, s=14, color="tab:blue")
    if xs:
        lim = (min(xs + ys) * 0.8, max(xs + ys) * 1.2)
        ax.plot(lim, lim, "k--", lw=0.8, label="no change")
        ax.set_xscale("log")
        ax.set_yscale("log")
        for axis in (ax.xaxis, ax.yaxis):
            axis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
            axis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.legend(fontsize=8)
    ax.set_xlabel("radar alone: 3D error RMSE (m)")
    ax.set_ylabel("with the ground camera: 3D error RMSE (m)")
    ax.set_title("each episode, the same seed")

    ax = axes[1, 0]
    weathers = sorted({r["weather"] for r in cam})
    payloads = sorted({r["payload"] for r in cam})
    x = np.arange(len(weathers))
    for j, payload in enumerate(payloads):
        right, counts = [], []
        for w in weathers:
            v = [r["payload_decision_right"] for r in cam if r["weather"] == w and r["payload"] == payload]
            v = [d for d in v if d is not None]  # episodes without a decision (a blind camera) left out
            right.append(np.mean(v) if v else np.nan)
            counts.append(len(v))
        pos = x + (j - (len(payloads) - 1) / 2) * 0.8 / len(payloads)
        ax.bar(pos, right, 0.8 / len(payloads), label=payload)
        for px, n in zip(pos, counts, strict=True):
            ax.text(px, 0.02, f"n={n}", ha="center", fontsize=7, color="black")
    ax.set_xticks(x, weathers)
    ax.set_ylim(0, 1.15)
    ax.set_ylabel("first payload decision right")
    ax.set_title("payload from the ground camera's crops alone, by weather (episodes that decided)")
    ax.legend(fontsize=8, title="payload", ncols=3, loc="upper center")

    ax = axes[1, 1]
    times = [r["payload_decision_s"] for r in cam if r["payload_decision_s"] is not None]
    ax.hist(times, bins=20, color="tab:blue")
    ax.set_xlabel(f"time of the payload decision after the first step (s), {len(times)} of {len(cam)} episodes")
    ax.set_ylabel("episodes")
    ax.set_title("when the ground camera decides")
    fig.savefig(path, dpi=110)
    plt.close(fig)
