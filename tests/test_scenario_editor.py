"""The scenario editor (SPEC §6): its draft, saving and loading, the env flying what was drawn, the
canvas driven by mouse events (Agg, no window) and ``cuav edit-scenario``."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml
from matplotlib.backend_bases import MouseEvent
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from cuav_cli.main import main
from cuav_env.config import TargetConfig, load_env_config
from cuav_env.envs.pursuit import PursuitEnv
from cuav_env.scenarios.draft import MAX_CURVES, DrawnCurve, ScenarioDraft, load_draft
from cuav_env.scenarios.editor import ScenarioEditor
from cuav_env.scenarios.flight_plan import altitude_ramp, read_flight_plan
from cuav_env.sensors.radar import RadarConfig
from perception.validation import ConfigError


def _two_curve_draft() -> ScenarioDraft:
    t = np.linspace(0.0, 1.0, 37)
    arc = np.column_stack([30.0 + 90.0 * t, 60.0 * np.sin(2.5 * t)])
    line = np.array([[60.0, -40.0], [0.0, 50.0]])
    draft = ScenarioDraft(points=50, env_options={"world": "flat", "perception": "oracle"})
    draft = draft.with_curve(DrawnCurve(arc, 25.0, 40.0, TargetConfig(model="mavic", payload="hanging", speed=8.0)))
    draft = draft.with_curve(DrawnCurve(line, 35.0, 35.0))
    return draft.with_radar(mounting_location=(-100.0, 20.0, 3.0), boresight_azimuth_deg=10.0,
                            detection_model="constant", detection_probability=0.8, range_limits=(5.0, 600.0))


def test_a_curve_is_resampled_by_length_onto_the_editors_altitude_ramp():
    corner = DrawnCurve(np.array([[0.0, 0.0], [30.0, 0.0], [30.0, 30.0]]), 20.0, 50.0)
    pts = corner.world_points(13)
    np.testing.assert_allclose(pts[:, 2], altitude_ramp(20.0, 50.0, 13))  # Alt_k = Alt_i + k (Alt_f - Alt_i) / (N-1)
    np.testing.assert_allclose(pts[[0, -1], :2], [[0.0, 0.0], [30.0, 30.0]])
    np.testing.assert_allclose(np.linalg.norm(np.diff(pts[:, :2], axis=0), axis=1), 5.0)  # 60 m in 12 equal steps
    assert corner.length_m == pytest.approx(60.0)
    hover = DrawnCurve(np.array([[5.0, 6.0]]), 30.0, 30.0).world_points(4)
    np.testing.assert_allclose(hover, [[5.0, 6.0, 30.0]] * 4)


def test_saving_writes_a_plan_and_a_yaml_the_env_reads_and_loading_gives_the_same_draft(tmp_path):
    draft = _two_curve_draft()
    plan_path, scenario_path = draft.save(tmp_path / "s")
    plan = read_flight_plan(plan_path)
    assert sorted(plan.curves) == [1, 2] and {len(c) for c in plan.curves.values()} == {50}
    np.testing.assert_allclose(plan.curve(1), draft.curves[0].world_points(50), atol=1e-9)
    options = yaml.safe_load(scenario_path.read_text())
    assert options["target"] == {"model": "mavic", "payload": "hanging", "speed": 8.0,
                                 "flight_plan": "flight_plan.txt", "flight_plan_curve": 1}
    assert options["other_targets"] == [{"flight_plan": "flight_plan.txt", "flight_plan_curve": 2}]
    assert options["world"] == "flat" and options["perception"] == "oracle"
    config = load_env_config(scenario_path)
    assert config.target.model == "mavic" and config.other_targets[0].flight_plan_curve == 2
    assert config.radar.mounting_location == (-100.0, 20.0, 3.0) and config.radar.detection_model == "constant"
    assert config.radar.range_limits == (5.0, 600.0) and config.radar.detection_probability == 0.8

    back = load_draft(tmp_path / "s")  # the folder: its scenario.yaml
    assert len(back.curves) == 2 and back.points == 50
    assert [c.drone.model for c in back.curves] == ["mavic", "phantom"] and back.curves[0].drone.speed == 8.0
    assert (back.curves[0].altitude_initial, back.curves[0].altitude_final) == pytest.approx((25.0, 40.0))
    assert back.radar == draft.radar and dict(back.env_options) == {"world": "flat", "perception": "oracle"}
    again_plan, again_yaml = back.save(tmp_path / "again")
    assert again_plan.read_text() == plan_path.read_text()  # load + save changes nothing
    assert yaml.safe_load(again_yaml.read_text()) == options

    bare = load_draft(plan_path)  # a plan without its YAML: Phantoms, the default radar
    assert [c.drone.model for c in bare.curves] == ["phantom", "phantom"] and bare.radar == RadarConfig()


def test_the_env_flies_what_was_drawn(tmp_path):
    draft = _two_curve_draft()
    _, scenario = draft.save(tmp_path)
    env = PursuitEnv(load_env_config(scenario))
    try:
        _, info = env.reset(seed=3)
        flown = draft.flight_plan_curves()
        np.testing.assert_allclose(info["truth"]["target_position"], flown[1][0], atol=0.05)
        np.testing.assert_allclose(info["other_targets"][0]["target_position"], flown[2][0], atol=0.05)
        assert env.config.radar == draft.radar
        for _ in range(60):  # 2 s
            _, _, terminated, _, info = env.step(np.zeros(4, dtype=np.float32))
            assert not terminated
        gaps = np.linalg.norm(flown[1][:, :2] - np.asarray(info["truth"]["target_position"])[:2], axis=1)
        assert gaps.min() < 2.0 and np.argmin(gaps) > 3  # on the drawn arc, some way along it
    finally:
        env.close()


def test_a_scenario_with_no_radar_is_saved_as_such(tmp_path):
    draft = _two_curve_draft().with_radar(None)
    _, scenario = draft.save(tmp_path)
    assert yaml.safe_load(scenario.read_text())["radar"] is None
    assert load_env_config(scenario).radar is None and load_draft(scenario).radar is None


def test_bad_drafts_and_files_are_refused_with_the_field_named(tmp_path):
    with pytest.raises(ConfigError, match="draw at least the target"):
        ScenarioDraft().save(tmp_path / "empty")
    assert not (tmp_path / "empty").exists()  # nothing written
    one = DrawnCurve(np.array([[0.0, 0.0], [10.0, 0.0]]))
    with pytest.raises(ConfigError) as err:
        ScenarioDraft(curves=(one,) * (MAX_CURVES + 1))
    assert err.value.field == "curves"
    for kwargs, field in (({"altitude_initial": -1.0}, "altitude_initial"), ({"altitude_final": float("nan")},
                                                                            "altitude_final")):
        with pytest.raises(ConfigError) as err:
            DrawnCurve(np.array([[0.0, 0.0]]), **kwargs)
        assert err.value.field == field
    with pytest.raises(ConfigError) as err:
        DrawnCurve(np.zeros((0, 2)))
    assert err.value.field == "points_xy"
    with pytest.raises(ConfigError) as err:
        ScenarioDraft().with_radar(detection_probability=1.0)  # Swerling 1 cannot have Pd = 1
    assert err.value.field == "radar.detection_probability"
    with pytest.raises(ConfigError) as err:
        ScenarioDraft(points=1)
    assert err.value.field == "points"
    with pytest.raises(ConfigError, match="the draft's curves and radar set them"):
        ScenarioDraft(env_options={"radar": None})
    no_plan = tmp_path / "no_plan.yaml"
    no_plan.write_text("world: flat\n")
    with pytest.raises(ConfigError, match="no flight_plan"):
        load_draft(no_plan)
    with pytest.raises(ConfigError, match="neither scenario.yaml nor flight_plan.txt"):
        load_draft(tmp_path)
    bad = tmp_path / "bad.txt"
    bad.write_text("Curve ID: 1\nX: 1, Y: 2\n")
    with pytest.raises(ConfigError, match="line 2"):
        load_draft(bad)


# --- the canvas, driven as a user would (Agg: no window) ------------------------------------------

def _editor(tmp_path, draft: ScenarioDraft | None = None) -> ScenarioEditor:
    fig = Figure(figsize=(14, 8.5))
    FigureCanvasAgg(fig)
    editor = ScenarioEditor(tmp_path / "out", draft, figure=fig)
    fig.canvas.draw()  # the axes' transforms as a window would have them
    fig.canvas.draw_idle = lambda *a, **k: None  # Agg would render the whole figure at every edit
    return editor


def _mouse(editor: ScenarioEditor, name: str, xy: tuple[float, float]) -> None:
    editor.ax.apply_aspect()  # what a draw does to the axes' box (equal scale)
    x, y = editor.ax.transData.transform(xy)
    event = MouseEvent(name, editor.figure.canvas, x, y, button=1)
    editor.figure.canvas.callbacks.process(name, event)


def _drag(editor: ScenarioEditor, points: list[tuple[float, float]]) -> None:
    _mouse(editor, "button_press_event", points[0])
    for p in points[1:]:
        _mouse(editor, "motion_notify_event", p)
    _mouse(editor, "button_release_event", points[-1])


def _click(editor: ScenarioEditor, button: str) -> None:
    ax = editor.buttons[button].ax
    x, y = ax.transAxes.transform((0.5, 0.5))
    for name in ("button_press_event", "button_release_event"):
        editor.figure.canvas.callbacks.process(name, MouseEvent(name, editor.figure.canvas, x, y, button=1))


def test_dragging_on_the_canvas_draws_a_curve_with_the_panels_settings(tmp_path):
    editor = _editor(tmp_path)
    editor.model.set_active(4)  # fpv
    editor.payload.set_active(1)  # attached
    editor.boxes["altitude_initial"].set_val("20")
    editor.boxes["altitude_final"].set_val("45")
    path = [(0.0, 0.0), (20.0, 5.0), (40.0, 20.0), (60.0, 40.0)]
    _drag(editor, path)
    (curve,) = editor.draft.curves
    np.testing.assert_allclose(curve.points_xy, path, atol=1e-6)
    assert (curve.drone.model, curve.drone.payload) == ("fpv", "attached")
    assert (curve.altitude_initial, curve.altitude_final) == (20.0, 45.0)
    _mouse(editor, "button_press_event", (10.0, -50.0))  # a click: a drone hovering there
    _mouse(editor, "button_release_event", (10.0, -50.0))
    assert len(editor.draft.curves) == 2 and editor.draft.curves[1].points_xy.shape == (1, 2)

    editor.boxes["altitude_final"].set_val("high")  # a bad value: nothing drawn, the status says why
    _drag(editor, [(0.0, 10.0), (50.0, 10.0)])
    assert len(editor.draft.curves) == 2
    assert "altitude_final" in editor.status.get_text() and "'high' is not a number" in editor.status.get_text()
    _click(editor, "undo")
    assert len(editor.draft.curves) == 1
    _click(editor, "clear")
    assert editor.draft.curves == ()
    _click(editor, "undo")
    assert len(editor.draft.curves) == 1


def test_the_radar_is_placed_aimed_and_set_from_the_panel(tmp_path):
    editor = _editor(tmp_path)
    editor.mode.set_active(1)  # place radar
    _drag(editor, [(-80.0, 40.0), (-60.0, 40.0), (-80.0, 80.0)])  # press places it, the drag aims it
    radar = editor.draft.radar
    assert radar.mounting_location[:2] == (-80.0, 40.0)
    assert radar.boresight_azimuth_deg == pytest.approx(90.0)
    assert editor.boxes["boresight_azimuth_deg"].text == "90"
    assert len(editor._history) == 1  # one placement, however long the drag
    editor.boxes["beam_azimuth_deg"].set_val("60")
    editor.boxes["max_range"].set_val("800")
    editor.boxes["height"].set_val("6")
    assert editor.draft.radar.field_of_view_deg == (60.0, 40.0)
    assert editor.draft.radar.range_limits == (5.0, 800.0) and editor.draft.radar.mounting_location[2] == 6.0
    editor.boxes["detection_probability"].set_val("1")  # Pd 1 needs the constant model
    assert "detection_probability" in editor.status.get_text() and editor.draft.radar.detection_probability == 0.9
    editor.radar_flags.set_active(1)  # constant Pd
    editor.boxes["detection_probability"].set_val("1")
    assert (editor.draft.radar.detection_model, editor.draft.radar.detection_probability) == ("constant", 1.0)
    box = editor.boxes["boresight_elevation_deg"]  # typing, then a click elsewhere, submits as Enter would
    box.begin_typing()
    box.text_disp.set_text("12")
    name = "button_press_event"
    editor.figure.canvas.callbacks.process(name, MouseEvent(name, editor.figure.canvas, 5, 5, button=1))
    assert editor.draft.radar.boresight_elevation_deg == 12.0 and not box.capturekeystrokes
    editor.radar_flags.set_active(0)  # radar off
    assert editor.draft.radar is None
    editor.radar_flags.set_active(0)  # and on again, as it was
    assert editor.draft.radar.range_limits == (5.0, 800.0)


def test_save_and_load_from_the_window(tmp_path):
    editor = _editor(tmp_path)
    _drag(editor, [(0.0, 0.0), (40.0, 0.0), (80.0, 30.0)])
    editor.boxes["points"].set_val("25")
    plan, scenario, preview = editor.save()
    assert preview.stat().st_size > 10_000 and "cuav demo --config" in editor.status.get_text()
    assert len(read_flight_plan(plan).curve(1)) == 25
    other = _editor(tmp_path)
    _click(other, "load")
    assert len(other.draft.curves) == 1 and other.draft.points == 25 and other.boxes["points"].text == "25"
    np.testing.assert_allclose(other.draft.flight_plan_curves()[1], editor.draft.flight_plan_curves()[1], atol=1e-9)
    empty = _editor(tmp_path / "elsewhere")
    _click(empty, "save")  # nothing drawn: refused in the status line, nothing written
    assert "draw at least the target" in empty.status.get_text() and not (tmp_path / "elsewhere" / "out").exists()


def test_the_command_draws_a_saved_scenario_and_says_when_no_window_can_open(tmp_path, capsys, monkeypatch):
    import matplotlib

    _two_curve_draft().save(tmp_path / "s")
    png = tmp_path / "view.png"
    assert main(["edit-scenario", "--load", str(tmp_path / "s"), "--png", str(png)]) == 0
    printed = capsys.readouterr().out
    summary = json.loads(printed[:printed.rindex("}") + 1])
    assert [c["model"] for c in summary["curves"]] == ["mavic", "phantom"] and summary["radar"]["max_range_m"] == 600
    assert png.stat().st_size > 10_000
    assert main(["edit-scenario", "--png", str(png)]) == 2
    assert "give --load" in capsys.readouterr().err
    monkeypatch.setattr(matplotlib, "get_backend", lambda: "agg")  # as on a machine with no display
    assert main(["edit-scenario", "--out", str(tmp_path / "o")]) == 2
    assert "cannot open a window" in capsys.readouterr().err


def test_the_canvas_axes_are_the_files_y_east_and_x_north(tmp_path):
    east = ScenarioDraft(points=3).with_curve(DrawnCurve(np.array([[0.0, 10.0], [100.0, 10.0]]), 30.0, 30.0))
    plan, _ = east.save(tmp_path)
    lines = plan.read_text().splitlines()
    assert lines[1:] == ["X: 10.0, Y: 0.0, Z: -30.0", "X: 10.0, Y: 50.0, Z: -30.0", "X: 10.0, Y: 100.0, Z: -30.0"]


def test_the_radars_coverage_is_drawn_from_east_towards_north_between_its_ranges():
    from cuav_env.scenarios.scenario_view import coverage_wedge

    radar = RadarConfig(mounting_location=(-100.0, 20.0, 3.0), boresight_azimuth_deg=20.0,
                        field_of_view_deg=(120.0, 40.0), range_limits=(50.0, 600.0))
    wedge = coverage_wedge(radar)
    assert (wedge.theta1, wedge.theta2, wedge.r, wedge.width) == (-40.0, 80.0, 600.0, 550.0)
    assert wedge.center == (-100.0, 20.0)
    north_east = np.array([-100.0, 20.0]) + 300.0 * np.array([np.cos(np.radians(60)), np.sin(np.radians(60))])
    south_east = np.array([-100.0, 20.0]) + 300.0 * np.array([np.cos(np.radians(-60)), np.sin(np.radians(-60))])
    path = wedge.get_path().transformed(wedge.get_patch_transform())
    assert path.contains_point(north_east) and not path.contains_point(south_east)
    assert not path.contains_point((-100.0 + 20.0, 20.0))  # inside the minimum range


def test_loading_keeps_the_yamls_drones_only_and_a_drawn_height_profile(tmp_path):
    from cuav_env.scenarios.flight_plan import write_flight_plan

    hill = np.column_stack([np.linspace(0.0, 100.0, 5), np.zeros(5), [30.0, 55.0, 80.0, 55.0, 30.0]])
    ramp = np.column_stack([np.zeros(5), np.linspace(0.0, 100.0, 5), np.linspace(20.0, 40.0, 5)])
    write_flight_plan(tmp_path / "plan.txt", {1: hill, 2: ramp, 3: ramp + 50.0})
    (tmp_path / "s.yaml").write_text("target: {flight_plan: plan.txt, flight_plan_curve: 2}\n")
    only = load_draft(tmp_path / "s.yaml")
    assert len(only.curves) == 1 and only.curves[0].heights is None  # a ramp: the canvas's own kind
    bare = load_draft(tmp_path / "plan.txt")
    assert len(bare.curves) == 3
    np.testing.assert_allclose(bare.curves[0].heights, hill[:, 2])
    plan, _ = bare.save(tmp_path / "again")
    np.testing.assert_allclose(read_flight_plan(plan).curve(1), hill)  # the profile survives load and save
    with pytest.raises(ConfigError) as err:
        load_draft(write_flight_plan(tmp_path / "low.txt", {4: hill - 40.0}))  # below the ground
    assert err.value.field == "load.altitude_initial" and "low.txt: curve 4" in str(err.value)


def test_the_panel_follows_the_draft_through_undo_load_and_refusals(tmp_path):
    editor = _editor(tmp_path)
    editor.boxes["max_range"].set_val("700")
    editor.radar_flags.set_active(0)  # radar off
    assert editor.draft.radar is None and editor.radar_flags.get_status()[0] is False
    editor.boxes["height"].set_val("9")  # typed while off: said, not done
    assert "radar: is off" in editor.status.get_text() and editor.draft.radar is None
    _click(editor, "undo")  # the radar is back, and so is its tick
    assert editor.draft.radar.range_limits[1] == 700.0 and editor.radar_flags.get_status()[0] is True
    _click(editor, "undo")  # the range edit taken back: the box shows the radar's own again
    assert editor.draft.radar.range_limits[1] == 2000.0 and editor.boxes["max_range"].text == "2000"
    editor.boxes["max_range"].set_val("700")
    editor.radar_flags.set_active(0)
    editor.mode.set_active(1)
    _drag(editor, [(-50.0, 0.0)])  # placing it while off: on again, with the settings it had
    assert editor.draft.radar.range_limits[1] == 700.0 and editor.radar_flags.get_status()[0] is True
    for bad in ("inf", "-5"):
        editor.boxes["height"].set_val(bad)
        assert "radar.height" in editor.status.get_text() and editor.draft.radar.mounting_location[2] == 2.0
        assert editor.boxes["height"].text == "2"
    editor.radar_flags.set_active(1)  # constant Pd, then Pd 1, then Swerling 1 again: refused
    editor.boxes["detection_probability"].set_val("1")
    editor.radar_flags.set_active(1)
    assert editor.draft.radar.detection_model == "constant" and editor.radar_flags.get_status()[1] is True
    assert "detection_probability" in editor.status.get_text()
    editor.boxes["points"].set_val("25")
    _click(editor, "undo")
    assert editor.draft.points == 100 and editor.boxes["points"].text == "100"

    _two_curve_draft().save(tmp_path / "out")  # Load: the panel shows the loaded radar
    assert not editor.saved
    _click(editor, "load")
    assert editor.saved and editor.radar_flags.get_status() == [True, True] and editor.boxes["points"].text == "50"
    assert editor.boxes["max_range"].text == "600"
    before = editor.draft
    editor.out = tmp_path / "nowhere"
    _click(editor, "load")  # a load that fails changes nothing
    assert editor.draft is before and "is not a file or folder" in editor.status.get_text()


def test_editing_a_loaded_scenario_saves_it_where_it_was():
    import argparse

    from cuav_cli.editor_cmd import _out_folder

    assert _out_folder(argparse.Namespace(out=None, load="runs/s1/scenario.yaml")) == "runs/s1"
    assert _out_folder(argparse.Namespace(out="elsewhere", load="runs/s1/scenario.yaml")) == "elsewhere"
    assert _out_folder(argparse.Namespace(out=None, load=None)) == "scenario"


def test_a_drawn_scenario_flies_as_a_team_with_one_observer_per_drawn_target(tmp_path, capsys):
    _, scenario = _two_curve_draft().save(tmp_path / "s")
    js = tmp_path / "team.json"
    assert main(["evaluate", "team", "--config", str(scenario), "--pairs", "2", "--episodes", "1", "--seconds", "1",
                 "--json", str(js), "--out", str(tmp_path / "figs")]) == 0
    result = json.loads(js.read_text())
    targets = result["config"]["team_options"]["targets"]
    assert [(t["model"], t["flight_plan_curve"]) for t in targets] == [("mavic", 1), ("phantom", 2)]
    assert result["config"]["team_options"]["env"]["other_targets"] == []
    for episode in result["episodes"]:  # each observer starts 30 m behind its own target's drawn start
        assert episode["range_m"]["max"] == pytest.approx(30.0, abs=0.5)
    assert main(["evaluate", "team", "--config", str(scenario), "--pairs", "1", "--episodes", "1", "--seconds", "1",
                 "--json", str(js), "--out", str(tmp_path / "figs")]) == 0
    options = json.loads(js.read_text())["config"]["team_options"]  # the drone without an observer: an intruder
    assert [t["flight_plan_curve"] for t in options["targets"]] == [1]
    assert [t["flight_plan_curve"] for t in options["env"]["other_targets"]] == [2]
    capsys.readouterr()
    one = ["evaluate", "team", "--config", str(scenario), "--episodes", "1", "--seconds", "1", "--json", str(js)]
    assert main([*one, "--pairs", "3"]) == 2
    assert "pairs: 3 is not allowed: the --config has 2 drone(s)" in capsys.readouterr().err
    assert main([*one, "--pairs", "1", "--targets", "fpv"]) == 2
    assert "not allowed with --targets" in capsys.readouterr().err
    plain = tmp_path / "plain.yaml"
    plain.write_text("world: flat\n")
    assert main(["evaluate", "team", "--config", str(plain), "--pairs", "1", "--json", str(js)]) == 2
    assert "needs a --config whose target flies a flight_plan curve" in capsys.readouterr().err
