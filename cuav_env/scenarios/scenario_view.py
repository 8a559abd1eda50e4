"""Drawing a :class:`~cuav_env.scenarios.draft.ScenarioDraft` from above (the editor's canvas and
its PNG preview): each curve as it will be flown (resampled, with its altitude ramp in the label),
the observer's start behind the target's first point, the radar as a red dot with its azimuth
coverage as a blue region out to its maximum range (SPEC §6).

Axes as in the published editor: horizontal = file Y (east, world x), vertical = file X (north,
world y), metres, equal scale.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Wedge

from cuav_env.scenarios.draft import DrawnCurve, ScenarioDraft
from cuav_env.scenarios.presets import PATH_OBSERVER_BEHIND_M, path_start
from cuav_env.sensors.radar import RadarConfig

CURVE_COLOURS = ("tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink",
                 "tab:olive", "tab:cyan", "tab:gray", "black", "gold")
MIN_SPAN_M = 400.0
"""Narrowest view :func:`view_limits` gives (m), so a short drawing is not blown up to fill the canvas."""


def curve_label(k: int, curve: DrawnCurve) -> str:
    """'1 target: phantom, none, 30→45 m, 6 m/s, 150 m' (curve id, role, drone, ramp, speed, length)."""
    role = "target" if k == 0 else "intruder"
    d = curve.drone
    profile = " (drawn profile)" if curve.heights is not None else ""
    return (f"{k + 1} {role}: {d.model}, {d.payload}, {curve.altitude_initial:g}→{curve.altitude_final:g} m{profile}, "
            f"{d.speed:g} m/s, {curve.length_m:.0f} m")


def view_limits(draft: ScenarioDraft, margin: float = 0.15) -> tuple[tuple[float, float], tuple[float, float]]:
    """(x, y) limits that hold every curve, the radar and the world's origin (the scenarios' start area),
    padded by ``margin``, at least MIN_SPAN_M wide."""
    pts = [np.zeros((1, 2)), *(c.points_xy for c in draft.curves)]
    if draft.radar is not None:
        pts.append(np.array([draft.radar.mounting_location[:2]]))
    xy = np.concatenate(pts)
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    centre, half = (lo + hi) / 2.0, max(float((hi - lo).max()) * (1.0 + 2.0 * margin), MIN_SPAN_M) / 2.0
    return (centre[0] - half, centre[0] + half), (centre[1] - half, centre[1] + half)


def coverage_wedge(radar: RadarConfig) -> Wedge:
    """The radar's azimuth coverage seen from above: between its minimum and maximum range, boresight ±
    half the azimuth beamwidth (angles from east towards north, as matplotlib's)."""
    x, y, _ = radar.mounting_location
    lo, hi = radar.range_limits
    az, beam = radar.boresight_azimuth_deg, radar.field_of_view_deg[0]
    start, end = (0.0, 360.0) if beam >= 360.0 else (az - beam / 2.0, az + beam / 2.0)
    return Wedge((x, y), hi, start, end, width=hi - lo, color="tab:blue", alpha=0.12, lw=0)


def draw_scenario(ax: Axes, draft: ScenarioDraft, *, limits: tuple | None = None, legend: bool = True) -> None:
    """Draw ``draft`` on ``ax`` (cleared first); ``limits`` ((x0, x1), (y0, y1)) keeps a view, None fits it."""
    ax.clear()
    for k, curve in enumerate(draft.curves):
        colour = CURVE_COLOURS[k % len(CURVE_COLOURS)]
        flown = curve.world_points(draft.points)
        ax.plot(flown[:, 0], flown[:, 1], "-", color=colour, lw=2.0, label=curve_label(k, curve))
        ax.plot(*flown[0, :2], "o", color=colour, ms=7)
        ax.plot(*flown[-1, :2], "s", color=colour, ms=7)
        if k == 0:
            observer, _, start, _ = path_start(flown, lambda x, y: 0.0)
            ax.plot(observer[0], observer[1], "D", color="tab:blue", ms=7, ls="none",
                    label=f"observer start, facing the target ({PATH_OBSERVER_BEHIND_M:g} m behind its first point)")
            ax.annotate("", xy=start[:2], xytext=observer[:2],
                        arrowprops={"arrowstyle": "->", "color": "tab:blue", "lw": 1.2})
    radar = draft.radar
    if radar is not None:
        x, y, _ = radar.mounting_location
        az, (beam_az, _) = radar.boresight_azimuth_deg, radar.field_of_view_deg
        reach = radar.range_limits[1]
        ax.add_patch(coverage_wedge(radar))
        a = math.radians(az)
        ax.plot([x, x + reach * math.cos(a)], [y, y + reach * math.sin(a)], ":", color="tab:blue", lw=1)
        text = (f"radar: boresight {az:g}° az / {radar.boresight_elevation_deg:g}° el, beam {beam_az:g}° × "
                f"{radar.field_of_view_deg[1]:g}°, Pd {radar.detection_probability:g} ({radar.detection_model}), "
                f"≤ {reach:g} m")
        ax.plot(x, y, "o", color="red", ms=9, label=text)
    (x0, x1), (y0, y1) = limits if limits is not None else view_limits(draft)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_autoscale_on(False)  # a stroke being drawn must not move the view
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("Y: east (m)")
    ax.set_ylabel("X: north (m)")
    ax.grid(True, alpha=0.3)
    if legend and (draft.curves or radar is not None):
        ax.legend(loc="upper left", fontsize=7, framealpha=0.85)


def save_preview(draft: ScenarioDraft, path: str | Path, title: str | None = None) -> Path:
    """The draft drawn from above as a PNG (no window; any matplotlib backend)."""
    fig = Figure(figsize=(9, 8), dpi=110)
    ax = fig.add_subplot(1, 1, 1)
    draw_scenario(ax, draft)
    ax.set_title(title or f"{len(draft.curves)} curve(s), {draft.points} points each")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path)
    return path
