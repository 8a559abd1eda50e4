"""The scenario editor's window (SPEC §6): draw each drone's path with the mouse on a top-view canvas,
pick its drone type, payload, speed and initial / final altitude, place and aim the radar, set its
beamwidths, detection probability and maximum range; undo, clear, save and load.

Built on matplotlib's own widgets (no extra dependency); it needs an interactive matplotlib backend
(TkAgg, QtAgg, …) to open a window, ``cuav edit-scenario`` says so when there is none. The state is a
:class:`~cuav_env.scenarios.draft.ScenarioDraft`; every edit replaces it with a new one (kept for
undo) and redraws.

Mouse, on the canvas (not while the toolbar's pan or zoom is on):

- mode *draw path*: press, drag and release draws one curve with the settings on the right (a click
  without dragging is a one-point curve: a drone hovering there). The first curve is the target's.
- mode *place radar*: press puts the radar there, dragging aims its boresight at the pointer.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.widgets import Button, CheckButtons, RadioButtons, TextBox

from cuav_env.config import PAYLOAD_KINDS, TargetConfig
from cuav_env.drones.catalog import TARGET_MODELS
from cuav_env.scenarios.draft import MAX_ALTITUDE_M, DrawnCurve, ScenarioDraft, load_draft
from cuav_env.scenarios.scenario_view import draw_scenario, save_preview, view_limits
from cuav_env.sensors.radar import RadarConfig
from perception.validation import ConfigError, check_number

MODES = ("draw path", "place radar")
MIN_STEP_FRACTION = 0.005
"""A dragged point is kept when it is this fraction of the view's width from the last one kept."""
PREVIEW_FILE = "scenario.png"

# the right-hand column, in figure fractions
_X0, _W = 0.73, 0.25


class _TextBox(TextBox):
    """A TextBox that redraws on a click elsewhere only when it was being typed in: matplotlib's redraws
    the whole figure for every box at every click, a dozen full redraws per mouse press here."""

    def stop_typing(self) -> None:
        if self.capturekeystrokes:
            super().stop_typing()


class ScenarioEditor:
    """The editor on ``figure`` (a new one when None). ``out`` is the folder Save writes and Load reads
    (``flight_plan.txt``, ``scenario.yaml``, ``scenario.png``); ``draft`` the scenario to start from."""

    def __init__(self, out: str | Path = "scenario", draft: ScenarioDraft | None = None,
                 figure: Figure | None = None) -> None:
        self.out = Path(out)
        self.draft = draft if draft is not None else ScenarioDraft()
        self._history: list[ScenarioDraft] = []
        self._stroke: list[tuple[float, float]] = []
        self._radar_pressed = False
        self._filling = False
        self.saved = True  # nothing to lose yet; False after any edit, True again after Save or Load
        self._last_radar = self.draft.radar or RadarConfig()
        self.figure = figure if figure is not None else Figure(figsize=(14, 8.5))
        self.ax = self.figure.add_axes((0.05, 0.09, 0.64, 0.86))
        self._limits = view_limits(self.draft)
        self._build_panel()
        self.status = self.figure.text(0.05, 0.02, "", fontsize=9, color="black")
        canvas = self.figure.canvas
        canvas.mpl_connect("button_press_event", self.on_press)
        canvas.mpl_connect("motion_notify_event", self.on_motion)
        canvas.mpl_connect("button_release_event", self.on_release)
        self.redraw(fit=True)
        self.say("draw the target's path with the mouse (press, drag, release); its settings are on the right")

    # --- the panel ------------------------------------------------------------------------------
    def _build_panel(self) -> None:
        fig, top = self.figure, [0.97]

        def take(height: float) -> tuple[float, float, float, float]:
            top[0] -= height + 0.008
            return (_X0, top[0], _W, height)

        def label(text: str) -> None:
            top[0] -= 0.022
            fig.text(_X0, top[0] + 0.004, text, fontsize=9, weight="bold")

        label("mouse")
        self.mode = RadioButtons(fig.add_axes(take(0.06)), MODES)
        label("next curve: drone type / payload")
        self.model = RadioButtons(fig.add_axes((_X0, top[0] - 0.118, _W * 0.48, 0.11)), TARGET_MODELS)
        self.payload = RadioButtons(fig.add_axes((_X0 + _W * 0.52, top[0] - 0.118, _W * 0.48, 0.11)),
                                    PAYLOAD_KINDS)
        top[0] -= 0.126
        self.boxes: dict[str, TextBox] = {}
        curve_fields = (("altitude_initial", "alt. initial (m)", "30"), ("altitude_final", "alt. final (m)", "30"),
                        ("speed", "speed (m/s)", "6"), ("points", "points per curve", str(self.draft.points)))
        for name, text, initial in curve_fields:
            self.boxes[name] = _TextBox(fig.add_axes(take(0.032)), text + " ", initial=initial, label_pad=0.02)
        self.boxes["points"].on_submit(self._on_points)
        label("radar")
        radar_fields = (("boresight_azimuth_deg", "boresight az (°)"), ("boresight_elevation_deg", "boresight el (°)"),
                        ("beam_azimuth_deg", "beamwidth az (°)"), ("beam_elevation_deg", "beamwidth el (°)"),
                        ("detection_probability", "Pd"), ("max_range", "max range (m)"), ("height", "height (m)"))
        for name, text in radar_fields:
            box = _TextBox(fig.add_axes(take(0.032)), text + " ", initial="", label_pad=0.02)
            box.on_submit(self._radar_setter(name))
            self.boxes[name] = box
        self.radar_flags = CheckButtons(fig.add_axes(take(0.06)), ("radar on", "constant Pd (else Swerling 1)"),
                                        (self.draft.radar is not None, self._constant_pd()))
        self.radar_flags.on_clicked(self._on_radar_flag)
        self._fill_radar_boxes()
        y = top[0] - 0.05
        self.buttons: dict[str, Button] = {}
        actions = (("undo", self.undo), ("clear", self.clear), ("save", self.save), ("load", self.load))
        for k, (name, action) in enumerate(actions):
            button = Button(fig.add_axes((_X0 + k * _W / 4, y, _W / 4 - 0.006, 0.045)), name.capitalize())
            button.on_clicked(lambda _event, act=action: self._guarded(act))
            self.buttons[name] = button

    def _sync_widgets(self) -> None:
        """Set the panel from the draft (after undo, load, placing the radar, a refused tick): the radar's
        boxes, its two ticks and the points box, without their callbacks editing anything."""
        self._fill_radar_boxes()
        flags = self.radar_flags
        wanted = (self.draft.radar is not None, self._constant_pd())
        flags.eventson = False
        try:
            for k, want in enumerate(wanted):
                if flags.get_status()[k] != want:
                    flags.set_active(k)
        finally:
            flags.eventson = True
        self._filling = True
        try:
            self.boxes["points"].set_val(str(self.draft.points))
        finally:
            self._filling = False

    def _constant_pd(self) -> bool:
        return self.draft.radar is not None and self.draft.radar.detection_model == "constant"

    def _fill_radar_boxes(self) -> None:
        r = self.draft.radar
        self._filling = True  # set_val fires the boxes' submit callbacks: not an edit
        values = {} if r is None else {
            "boresight_azimuth_deg": r.boresight_azimuth_deg, "boresight_elevation_deg": r.boresight_elevation_deg,
            "beam_azimuth_deg": r.field_of_view_deg[0], "beam_elevation_deg": r.field_of_view_deg[1],
            "detection_probability": r.detection_probability, "max_range": r.range_limits[1],
            "height": r.mounting_location[2]}
        try:
            for name, value in values.items():
                self.boxes[name].set_val(f"{value:.10g}")
        finally:
            self._filling = False

    # --- edits ----------------------------------------------------------------------------------
    def _apply(self, draft: ScenarioDraft, message: str) -> None:
        self._history.append(self.draft)
        self.draft = draft
        self.saved = False
        self.redraw()
        self.say(message)

    def _guarded(self, action: Callable[[], Any]) -> None:
        """Run an edit; a bad value is shown in the status line (the window stays open, nothing changes)."""
        try:
            action()
        except (ConfigError, OSError) as err:
            self.say(f"not done: {err}", error=True)

    def _number(self, name: str) -> float:
        text = self.boxes[name].text.strip()
        try:
            return float(text)
        except ValueError:
            raise ConfigError(name, f"{text!r} is not a number") from None

    def curve_settings(self) -> dict[str, Any]:
        """What the next curve gets: altitudes and a TargetConfig (checked; ConfigError names the field)."""
        drone = TargetConfig.from_dict({"model": self.model.value_selected, "payload": self.payload.value_selected,
                                        "speed": self._number("speed")}, path="drone")
        return {"altitude_initial": self._number("altitude_initial"),
                "altitude_final": self._number("altitude_final"), "drone": drone}

    def add_curve(self, points_xy: np.ndarray) -> None:
        """Add a drawn curve with the panel's settings."""
        curve = DrawnCurve(points_xy=np.asarray(points_xy, dtype=float), **self.curve_settings())
        draft = self.draft.with_curve(curve)
        role = "target" if len(draft.curves) == 1 else "intruder"
        self._apply(draft, f"curve {len(draft.curves)} ({role}): {len(curve.points_xy)} points drawn, "
                           f"{curve.length_m:.0f} m; saved as {draft.points} points")

    def place_radar(self, x: float, y: float, aim: tuple[float, float] | None = None) -> None:
        """Put the radar at (x, y) (its height kept); ``aim`` turns its boresight towards that point."""
        base = self.draft.radar or self._last_radar  # placing it while it is off turns it on, as it was
        x, y = round(float(x), 1), round(float(y), 1)  # a mouse's precision, and a readable YAML
        fields: dict[str, Any] = {"mounting_location": (x, y, base.mounting_location[2])}
        if aim is not None and math.hypot(aim[0] - x, aim[1] - y) > 0:
            fields["boresight_azimuth_deg"] = round(math.degrees(math.atan2(aim[1] - y, aim[0] - x)) % 360.0, 1)
        self._apply(self.draft.with_radar(base, **fields), f"radar at ({x:.0f}, {y:.0f}) m")
        self._sync_widgets()

    def _radar_setter(self, name: str) -> Callable[[str], None]:
        def submit(_text: str) -> None:
            r = self.draft.radar
            if self._filling or not self.boxes[name].text.strip():
                return
            if r is None:
                raise ConfigError("radar", "is off; tick 'radar on' (or place it) before setting its values")
            value = self._number(name)
            if name == "height":
                check_number("radar.height", value, ge=0.0, le=MAX_ALTITUDE_M)
            current = {"beam_azimuth_deg": r.field_of_view_deg[0], "beam_elevation_deg": r.field_of_view_deg[1],
                       "max_range": r.range_limits[1], "height": r.mounting_location[2]}.get(name)
            if current is None:
                current = getattr(r, name)
            if value == current:
                return
            fields = {
                "beam_azimuth_deg": {"field_of_view_deg": (value, r.field_of_view_deg[1])},
                "beam_elevation_deg": {"field_of_view_deg": (r.field_of_view_deg[0], value)},
                "max_range": {"range_limits": (r.range_limits[0], value)},
                "height": {"mounting_location": (*r.mounting_location[:2], value)},
            }.get(name, {name: value})
            self._apply(self.draft.with_radar(**fields), f"radar {name} = {value:g}")
        def guarded(text: str) -> None:
            self._guarded(lambda: submit(text))
            if not self._filling:
                self._sync_widgets()  # a refused value goes back to the radar's own
        return guarded

    def _on_radar_flag(self, flag: str) -> None:
        self._guarded(lambda: self._radar_flag(flag))
        self._sync_widgets()  # a refused change (Swerling 1 with Pd = 1) shows the draft's state again

    def _radar_flag(self, flag: str) -> None:
        on, constant = self.radar_flags.get_status()
        if flag == "radar on":
            if on == (self.draft.radar is not None):
                return
            if on:
                self._apply(self.draft.with_radar(self._last_radar), "radar on")
            else:
                self._last_radar = self.draft.radar
                self._apply(self.draft.with_radar(None), "no radar (the scenario flies without one)")
        elif self.draft.radar is not None and constant != self._constant_pd():
            model = "constant" if constant else "swerling1"
            self._apply(self.draft.with_radar(detection_model=model), f"radar detection model {model}")

    def _on_points(self, _text: str) -> None:
        def set_points() -> None:
            text = self.boxes["points"].text.strip()
            if not text.isdigit():
                raise ConfigError("points", f"{text!r} is not a whole number")
            if int(text) != self.draft.points:
                self._apply(self.draft.with_points(int(text)), f"every curve saved as {int(text)} points")
        self._guarded(set_points)

    def undo(self) -> None:
        """Back to the draft before the last edit."""
        if not self._history:
            self.say("nothing to undo")
            return
        self.draft = self._history.pop()
        self.saved = False
        self.redraw()
        self._sync_widgets()
        self.say(f"undone; {len(self.draft.curves)} curve(s)")

    def clear(self) -> None:
        """Remove every curve (the radar stays; Undo brings them back)."""
        self._apply(self.draft.cleared(), "cleared")

    def save(self) -> tuple[Path, Path, Path]:
        """Write flight_plan.txt, scenario.yaml and scenario.png into ``out``."""
        plan, scenario = self.draft.save(self.out)
        preview = save_preview(self.draft, self.out / PREVIEW_FILE)
        self.saved = True
        self.say(f"saved {plan}, {scenario}, {preview}; fly it: cuav demo --config {scenario}")
        return plan, scenario, preview

    def load(self, path: str | Path | None = None) -> None:
        """Load a scenario.yaml, a flight_plan.txt or a folder (default: ``out``)."""
        source = Path(path) if path is not None else self.out
        self._apply(load_draft(source), f"loaded {source}")
        self.saved = True
        self._sync_widgets()
        self.redraw(fit=True)

    # --- mouse ----------------------------------------------------------------------------------
    def _usable(self, event: Any) -> bool:
        toolbar = getattr(self.figure.canvas, "toolbar", None)
        busy = toolbar is not None and str(getattr(toolbar, "mode", "")) != ""
        return event.inaxes is self.ax and event.button == 1 and not busy and event.xdata is not None

    def on_press(self, event: Any) -> None:
        """Mouse press on the canvas: start a curve, or place the radar."""
        if not self._usable(event):
            return
        if self.mode.value_selected == "place radar":
            self._radar_pressed = True
            self._guarded(lambda: self.place_radar(event.xdata, event.ydata))
            return
        self._stroke = [(event.xdata, event.ydata)]
        (self._stroke_line,) = self.ax.plot([event.xdata], [event.ydata], "-", color="black", lw=1)
        self.figure.canvas.draw_idle()

    def on_motion(self, event: Any) -> None:
        """Mouse motion: extend the curve being drawn, or aim the radar being placed."""
        if event.inaxes is not self.ax or event.xdata is None:
            return
        if self._radar_pressed and self.draft.radar is not None:
            x, y, _ = self.draft.radar.mounting_location
            near = MIN_STEP_FRACTION * abs(np.subtract(*self.ax.get_xlim()))
            if math.hypot(event.xdata - x, event.ydata - y) > near:  # over the dot the direction is noise
                self._guarded(lambda: self._aim(x, y, (event.xdata, event.ydata)))
        elif self._stroke:
            step = MIN_STEP_FRACTION * abs(np.subtract(*self.ax.get_xlim()))
            if math.dist(self._stroke[-1], (event.xdata, event.ydata)) >= step:
                self._stroke.append((event.xdata, event.ydata))
                self._stroke_line.set_data(*zip(*self._stroke, strict=True))
                self.figure.canvas.draw_idle()

    def _aim(self, x: float, y: float, at: tuple[float, float]) -> None:
        # a drag is one edit: replace the draft the press made instead of stacking one per motion event
        azimuth = round(math.degrees(math.atan2(at[1] - y, at[0] - x)) % 360.0, 1)
        self.draft = self.draft.with_radar(boresight_azimuth_deg=azimuth)
        self.redraw()
        self._fill_radar_boxes()

    def on_release(self, event: Any) -> None:
        """Mouse release: the curve being drawn is added with the panel's settings."""
        if self._radar_pressed:
            self._radar_pressed = False
            return
        if not self._stroke:
            return
        if event.inaxes is self.ax and event.xdata is not None and math.dist(self._stroke[-1],
                                                                              (event.xdata, event.ydata)) > 0:
            self._stroke.append((event.xdata, event.ydata))
        stroke, self._stroke = np.array(self._stroke), []
        self._guarded(lambda: self.add_curve(stroke))
        self.redraw()

    # --- view -----------------------------------------------------------------------------------
    def redraw(self, fit: bool = False) -> None:
        """Draw the draft again, keeping the view unless ``fit``."""
        if fit:
            self._limits = view_limits(self.draft)
        elif self.ax.has_data():
            self._limits = (self.ax.get_xlim(), self.ax.get_ylim())
        draw_scenario(self.ax, self.draft, limits=self._limits)
        self.ax.set_title("scenario editor: the first curve is the target's; Save writes "
                          f"{self.out}/{{flight_plan.txt, scenario.yaml, {PREVIEW_FILE}}}", fontsize=9)
        self.figure.canvas.draw_idle()

    def say(self, message: str, error: bool = False) -> None:
        """Show ``message`` in the status line."""
        self.status.set_text(message)
        self.status.set_color("tab:red" if error else "black")
        self.figure.canvas.draw_idle()
