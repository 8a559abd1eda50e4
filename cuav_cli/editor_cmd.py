"""``cuav edit-scenario``: the scenario editor's window, or (``--png``) a scenario drawn to a PNG."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

from perception.validation import ConfigError, check_number, check_output

if TYPE_CHECKING:
    from cuav_env.scenarios.draft import ScenarioDraft

NON_INTERACTIVE = {"agg", "cairo", "pdf", "pgf", "ps", "svg", "template"}


def _interactive_backend() -> str:
    """The matplotlib backend a window opens with; ConfigError when it cannot open one. Checked after
    pyplot is imported: a backend asked for (MPLBACKEND) that cannot start falls back to Agg there."""
    import matplotlib
    import matplotlib.pyplot  # noqa: F401  (resolves the backend)

    backend = str(matplotlib.get_backend()).lower()
    if backend in NON_INTERACTIVE or backend.startswith("module://matplotlib_inline"):
        raise ConfigError("backend", f"matplotlib's backend is {backend!r}, which cannot open a window (no display, "
                                     "or no GUI toolkit: e.g. install your system's python3-tk and set "
                                     "MPLBACKEND=TkAgg); to draw a saved scenario without a window use --png FILE")
    return backend


def summary(draft: ScenarioDraft) -> dict[str, Any]:
    """What a scenario holds, for the command's printout."""
    curves = [{"curve_id": k + 1, "role": "target" if k == 0 else "intruder", "model": c.drone.model,
               "payload": c.drone.payload, "speed_m_s": c.drone.speed, "length_m": round(c.length_m, 1),
               "altitude_m": [c.altitude_initial, c.altitude_final]} for k, c in enumerate(draft.curves)]
    radar = None if draft.radar is None else {
        "position_m": list(draft.radar.mounting_location), "boresight_deg": [draft.radar.boresight_azimuth_deg,
                                                                            draft.radar.boresight_elevation_deg],
        "beamwidth_deg": list(draft.radar.field_of_view_deg), "detection_probability":
            draft.radar.detection_probability, "detection_model": draft.radar.detection_model,
        "max_range_m": draft.radar.range_limits[1]}
    return {"points_per_curve": draft.points, "curves": curves, "radar": radar}


def _cmd_edit_scenario(args: argparse.Namespace) -> int:
    from cuav_env.scenarios.draft import ScenarioDraft, load_draft

    draft = load_draft(args.load) if args.load else ScenarioDraft()
    if args.points is not None:
        check_number("points", args.points, ge=2, integer=True)
        draft = draft.with_points(args.points)
    if args.png:
        from cuav_env.scenarios.scenario_view import save_preview

        if not args.load:
            raise ConfigError("load", "--png draws a saved scenario: give --load FILE|FOLDER")
        path = check_output("png", args.png, folder=False)
        save_preview(draft, path, title=str(args.load))
        print(json.dumps(summary(draft), indent=2))
        print(f"wrote {path}")
        return 0
    _interactive_backend()
    import matplotlib.pyplot as plt

    from cuav_env.scenarios.editor import ScenarioEditor

    out = check_output("out", _out_folder(args), folder=True)
    figure = plt.figure(figsize=(14, 8.5))
    editor = ScenarioEditor(out, draft, figure=figure)
    figure.canvas.manager.set_window_title(f"cuav scenario editor: {Path(out)}")
    plt.show()
    if editor.draft.curves:
        print(json.dumps(summary(editor.draft), indent=2))
    if not editor.saved:
        print(f"cuav edit-scenario: the window was closed with edits not saved (the last Save is in {out})")
    return 0


def _out_folder(args: argparse.Namespace) -> str:
    """--out, or the folder of --load (so editing a scenario again saves it where it was), or ./scenario."""
    if args.out is not None:
        return args.out
    if args.load:
        loaded = Path(args.load)
        return str(loaded if loaded.is_dir() else loaded.parent)
    return "scenario"


def add_edit_scenario_parser(sub: argparse._SubParsersAction) -> None:
    """Register ``cuav edit-scenario``."""
    p = sub.add_parser("edit-scenario", help="draw drone paths and place the radar (SPEC §6's editor); saves "
                                             "flight_plan.txt + scenario.yaml for cuav demo --config",
                       description="Opens the scenario editor: draw each drone's path with the mouse, pick its "
                                   "type, payload, speed and altitudes, place and aim the radar; Save writes "
                                   "OUT/flight_plan.txt, OUT/scenario.yaml and OUT/scenario.png. With --png, draws "
                                   "a saved scenario without a window.")
    p.add_argument("--out", default=None, help="folder Save writes and Load reads (default: the --load folder, "
                                                 "else ./scenario)")
    p.add_argument("--load", default=None, help="start from a scenario.yaml, a flight_plan.txt or a folder")
    p.add_argument("--points", type=int, default=None, help="points every curve is saved with (default 100, or "
                                                            "the loaded plan's)")
    p.add_argument("--png", default=None, help="no window: draw the --load scenario to this PNG and print it")
    p.set_defaults(func=_cmd_edit_scenario)
