"""The policy comparison as a PNG: one panel per figure, scenarios on x, a bar per policy."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

PANELS = (("in_view_fraction", "time with the target in view"),
          ("in_standoff_fraction", "time inside the stand-off band"),
          ("reward_per_step", "reward per step"))
LAST_PANEL = {True: ("centring_error_px", "distance of the target from the image centre, mean (px)"),
              False: ("position_rmse_m", "3D error of the belief, RMSE (m)")}
"""The fourth panel: the centring error with the oracle (its belief is the truth), the belief's error otherwise."""
ACQUISITION = (("time_to_standoff_s", "time to the stand-off band (s)"),
               ("time_to_camera_lock_s", "time to the camera's lock: the track took a detection in 5 of 7 steps (s)"))
"""The last two panels: how soon the band is reached and the camera has the target."""


def plot_policy_comparison(result: Mapping[str, Any], path: Path) -> None:
    """Bars: the mean over episodes with its 90 % interval; dots: the episodes; a red x per crash."""
    cfg = result["config"]
    scenarios, names = cfg["scenarios"], cfg["policies"]
    episodes = result["episodes"]
    perception = cfg["env_options"].get("perception", "oracle")
    oracle = perception == "oracle"
    panels = (*PANELS, LAST_PANEL[oracle], *ACQUISITION)
    fig, axes = plt.subplots(2, 3, figsize=(17, 7.5), constrained_layout=True)
    width = 0.8 / len(names)
    x = np.arange(len(scenarios))
    colours = plt.get_cmap("tab10")
    for ax, (figure, label) in zip(axes.flat, panels, strict=True):
        for j, name in enumerate(names):
            means, lows, highs = [], [], []
            for s in scenarios:
                summ = result["by_policy"][name]["by_scenario"][s][figure]
                m = summ["mean"] if summ["mean"] is not None else np.nan
                lo, hi = summ["ci90"] if summ["ci90"] else (m, m)
                means.append(m)
                lows.append(m - lo)
                highs.append(hi - m)
            xs = x - 0.4 + width * (j + 0.5)
            ax.bar(xs, means, width * 0.9, yerr=[lows, highs], capsize=3, color=colours(j), alpha=0.55, label=name)
            for k, s in enumerate(scenarios):
                mine = [e for e in episodes if e["policy"] == name and e["scenario"] == s]
                vals = np.array([np.nan if e[figure] is None else e[figure] for e in mine], dtype=float)
                jitter = np.linspace(-0.25, 0.25, len(vals)) * width if len(vals) > 1 else np.zeros(len(vals))
                ax.scatter(xs[k] + jitter, vals, s=10, color=colours(j), zorder=3)
                crashed = np.array([bool(e["crashed"]) for e in mine])
                if crashed.any():  # at the top edge: a crash's figure may be undefined, never "perfect"
                    ax.scatter(xs[k] + jitter[crashed], np.full(int(crashed.sum()), 0.97), marker="x", s=40,
                               color="red", zorder=4, transform=ax.get_xaxis_transform(), clip_on=False)
                n = int(np.isfinite(vals).sum())
                if n < len(mine):  # episodes without this figure (never in view, no track)
                    ax.annotate(f"n={n}", (xs[k], 0.02), xycoords=("data", "axes fraction"), ha="center",
                                fontsize=7)
        ax.set_xticks(x, scenarios)
        ax.set_title(label)
        ax.grid(axis="y", alpha=0.3)
        if figure.endswith("fraction"):
            ax.set_ylim(0.0, 1.05)
    fig.legend(*axes.flat[0].get_legend_handles_labels(), loc="outside lower center", ncols=len(names))
    ground = cfg["env_options"].get("ground_camera")
    sensors = "" if not ground else f", ground camera {ground if isinstance(ground, str) else 'on'}"
    others = cfg["env_options"].get("other_targets") or []
    if others:
        told = "designated" if cfg["env_options"].get("designate_target", True) else "not designated"
        off = cfg["env_options"].get("designation_std")
        if told == "designated" and off and any(off):
            told += f" off by σ {off[0]:g} m, {off[1]:g} m/s"
        sensors += f", {len(others)} other intruder{'s' if len(others) > 1 else ''} (target {told})"
    fig.suptitle(f"{cfg['episodes']} seeded episode(s) of {cfg['seconds']:g} s per scenario, perception "
                 f"{perception}{sensors}\nbars: mean with its 90 % interval (from 3 episodes on); dots: episodes; "
                 "red x (top): a crash; n=: episodes where the figure exists")
    fig.savefig(path, dpi=110)
    plt.close(fig)
