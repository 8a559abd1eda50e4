"""What the scenario editor holds (SPEC §6): drawn drone paths, each drone's type, altitudes and the
radar, saved as a ``flight_plan.txt`` and an env YAML that ``cuav demo --config`` flies.

A :class:`ScenarioDraft` is plain data with no drawing library: the editor's canvas
(:mod:`cuav_env.scenarios.editor`) replaces its draft with ``draft.with_...`` copies, and scripts
can build one directly. Canvas coordinates are the world's top view in metres: the canvas's
horizontal axis is the file's Y (east, world x), its vertical axis the file's X (north, world y), as
in the published editor. Every curve is resampled by length to ``points`` points and given the
editor's altitude ramp, Alt_k = Alt_init + k·(Alt_final − Alt_init)/(N − 1).

The first curve is the target's; the others are intruders beside it (``other_targets``). Saving
writes ``flight_plan.txt`` (curve ids 1, 2, … in that order) and ``scenario.yaml``; loading reads a
``scenario.yaml`` written so (or by hand: options the editor does not show are kept as they are) or a
bare ``flight_plan.txt`` (every curve a Phantom with no payload, the default radar).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from cuav_env.config import MAX_OTHER_TARGETS, EnvConfig, TargetConfig, load_env_config
from cuav_env.scenarios.flight_plan import altitude_ramp, read_flight_plan, resample, write_flight_plan
from cuav_env.sensors.radar import RadarConfig
from perception.validation import ConfigError, check_number

MAX_CURVES = 1 + MAX_OTHER_TARGETS
"""The target and at most MAX_OTHER_TARGETS intruders."""
MAX_ALTITUDE_M = 2000.0
MAX_POINTS_PER_CURVE = 10_000
PLAN_FILE = "flight_plan.txt"
SCENARIO_FILE = "scenario.yaml"


@dataclass(frozen=True, eq=False)
class DrawnCurve:
    """One drone's drawn path: canvas points (world x east, y north; m), its altitude ramp's ends (m,
    world heights) and the drone (a :class:`TargetConfig`; its flight plan is set when saved).

    ``heights`` (one per point, m) replaces the ramp: a loaded curve whose heights are not a ramp keeps
    them (the canvas draws ramps only)."""

    points_xy: np.ndarray
    altitude_initial: float = 30.0
    altitude_final: float = 30.0
    drone: TargetConfig = field(default_factory=TargetConfig)
    heights: np.ndarray | None = None

    def __post_init__(self) -> None:
        p = np.array(self.points_xy, dtype=float).reshape(-1, 2) if np.size(self.points_xy) else np.zeros((0, 2))
        if len(p) == 0 or not np.isfinite(p).all():
            raise ConfigError("points_xy", f"{len(p)} points (finite: {bool(np.isfinite(p).all())}) are not "
                                           "allowed; a curve needs at least one finite (x, y) point")
        p.setflags(write=False)
        object.__setattr__(self, "points_xy", p)
        for name in ("altitude_initial", "altitude_final"):
            check_number(name, getattr(self, name), ge=0.0, le=MAX_ALTITUDE_M)
        if not isinstance(self.drone, TargetConfig):
            raise ConfigError("drone", f"{self.drone!r} is not a TargetConfig")
        if self.heights is not None:
            h = np.array(self.heights, dtype=float).reshape(-1)
            if len(h) != len(p) or not np.isfinite(h).all() or h.min() < 0.0 or h.max() > MAX_ALTITUDE_M:
                raise ConfigError("heights", f"{len(h)} heights are not allowed; give one finite height in "
                                             f"[0, {MAX_ALTITUDE_M:g}] m per point ({len(p)})")
            h.setflags(write=False)
            object.__setattr__(self, "heights", h)

    def world_points(self, n: int) -> np.ndarray:
        """(n, 3) world points: the drawing resampled by length (kept as it is when it has n points, as
        ``write_flight_plan`` does, so loading and saving again changes nothing), heights on the altitude
        ramp (or ``heights``, resampled with the points)."""
        if self.heights is not None:
            xyz = np.column_stack([self.points_xy, self.heights])
            return xyz.copy() if len(xyz) == n else resample(xyz, n)
        xy = self.points_xy if len(self.points_xy) == n else resample(
            np.column_stack([self.points_xy, np.zeros(len(self.points_xy))]), n)[:, :2]
        return np.column_stack([xy, altitude_ramp(self.altitude_initial, self.altitude_final, n)])

    @property
    def length_m(self) -> float:
        """Length of the drawn path on the canvas (m)."""
        return float(np.linalg.norm(np.diff(self.points_xy, axis=0), axis=1).sum())


def _default_radar() -> RadarConfig | None:
    return EnvConfig().radar


@dataclass(frozen=True, eq=False)
class ScenarioDraft:
    """The editor's whole state: curves (the first is the target's), the radar (None: no radar), the
    number of points each curve is saved with, and any other env options to keep (``env_options``)."""

    curves: tuple[DrawnCurve, ...] = ()
    radar: RadarConfig | None = field(default_factory=_default_radar)
    points: int = 100
    env_options: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "curves", tuple(self.curves))
        if len(self.curves) > MAX_CURVES:
            raise ConfigError("curves", f"{len(self.curves)} curves are not allowed; at most {MAX_CURVES} (the "
                                        f"target and {MAX_OTHER_TARGETS} other intruders)")
        check_number("points", self.points, ge=2, le=MAX_POINTS_PER_CURVE, integer=True)
        if self.radar is not None and not isinstance(self.radar, RadarConfig):
            raise ConfigError("radar", f"{self.radar!r} is not a RadarConfig or None")
        taken = {"target", "other_targets", "radar"} & set(self.env_options)
        if taken:
            raise ConfigError("env_options", f"{sorted(taken)} are not allowed here; the draft's curves and radar "
                                             "set them")

    # --- edits: each returns a new draft -------------------------------------------------------
    def with_curve(self, curve: DrawnCurve) -> ScenarioDraft:
        """A copy with ``curve`` added after the others."""
        return dataclasses.replace(self, curves=(*self.curves, curve))

    def cleared(self) -> ScenarioDraft:
        """A copy with no curves (the radar, points and other options kept)."""
        return dataclasses.replace(self, curves=())

    def with_radar(self, radar: RadarConfig | Mapping[str, Any] | None = None, **fields: Any) -> ScenarioDraft:
        """A copy with a radar: ``radar`` as given, or the present one's (the default's when there is
        none) with ``fields`` changed, e.g. ``with_radar(mounting_location=(0, 50, 2))``; checked by
        :class:`RadarConfig`, so a bad value is a ConfigError naming ``radar.<field>``."""
        if isinstance(radar, RadarConfig) and not fields:
            return dataclasses.replace(self, radar=radar)
        if radar is None and not fields:
            return dataclasses.replace(self, radar=None)
        base = radar if radar is not None else (self.radar or RadarConfig())
        data = base.to_dict() if isinstance(base, RadarConfig) else dict(base)
        return dataclasses.replace(self, radar=RadarConfig.from_dict({**data, **fields}, path="radar"))

    def with_points(self, points: int) -> ScenarioDraft:
        """A copy saving every curve with ``points`` points."""
        return dataclasses.replace(self, points=points)

    # --- saving and what the env gets -----------------------------------------------------------
    def flight_plan_curves(self) -> dict[int, np.ndarray]:
        """World-frame curves by id (1, 2, …), each ``points`` long: what ``flight_plan.txt`` holds."""
        return {k + 1: c.world_points(self.points) for k, c in enumerate(self.curves)}

    def env_dict(self, plan_file: str = PLAN_FILE) -> dict[str, Any]:
        """The env options of this scenario (plain data; ``plan_file`` as the target's flight plan)."""
        if not self.curves:
            raise ConfigError("curves", "an empty scenario is not allowed; draw at least the target's path")
        out: dict[str, Any] = dict(self.env_options)
        drones = [_changed(c.drone.to_dict(), TargetConfig().to_dict()) for c in self.curves]
        for k, d in enumerate(drones):
            d.update(flight_plan=plan_file, flight_plan_curve=k + 1)
        out["target"] = drones[0]
        if len(drones) > 1:
            out["other_targets"] = drones[1:]
        out["radar"] = None if self.radar is None else _changed(self.radar.to_dict(), RadarConfig().to_dict())
        return out

    def save(self, folder: str | Path) -> tuple[Path, Path]:
        """Write ``flight_plan.txt`` and ``scenario.yaml`` into ``folder`` (created); the YAML is checked
        by loading it as an env config before this returns. Returns both paths."""
        folder = Path(folder)
        options = self.env_dict(PLAN_FILE)  # refuses an empty draft before anything is written
        folder.mkdir(parents=True, exist_ok=True)
        plan = write_flight_plan(folder / PLAN_FILE, self.flight_plan_curves(), points=self.points)
        scenario = folder / SCENARIO_FILE
        header = ("# written by the cuav scenario editor (cuav edit-scenario); fly it with\n"
                  f"#   cuav demo --config {scenario}\n")
        scenario.write_text(header + yaml.safe_dump(_plain(options), sort_keys=False), encoding="utf-8")
        load_env_config(scenario)  # what was written flies: a bad combination is refused here, not later
        return plan, scenario


def load_draft(path: str | Path) -> ScenarioDraft:
    """A draft from a ``scenario.yaml`` (its target's flight plan read for the paths), a bare
    ``flight_plan.txt``, or a folder holding either (``scenario.yaml`` first).

    A curve's altitude ramp is taken from its first and last heights; a curve whose heights are not that
    ramp keeps them (``DrawnCurve.heights``). From a YAML, the curves its drones fly, in its order (the
    target first; the plan's other curves are left out, as the env leaves them); from a bare plan, every
    curve by id, each a Phantom with no payload, and the default radar."""
    path = Path(path)
    if path.is_dir():
        for name in (SCENARIO_FILE, PLAN_FILE):
            if (path / name).is_file():
                return load_draft(path / name)
        raise ConfigError("load", f"{str(path)!r} holds neither {SCENARIO_FILE} nor {PLAN_FILE}")
    if not path.is_file():
        raise ConfigError("load", f"{str(path)!r} is not a file or folder")
    if path.suffix.lower() in (".yaml", ".yml"):
        return _from_yaml(path)
    plan = read_flight_plan(path)
    if len(plan.curves) > MAX_CURVES:
        raise ConfigError("load", f"{str(path)!r} holds {len(plan.curves)} curves; the editor holds at most "
                                  f"{MAX_CURVES} (the target and {MAX_OTHER_TARGETS} intruders)")
    return ScenarioDraft(curves=tuple(_curve(plan.curves[cid], TargetConfig(), f"{path}: curve {cid}")
                                      for cid in sorted(plan.curves)),
                         points=_points_of(plan.curves.values()))


def _from_yaml(path: Path) -> ScenarioDraft:
    config = load_env_config(path)  # checks every option; relative plan paths taken from the YAML's folder
    raw = yaml.safe_load(path.read_text(encoding="utf-8")) or {}
    drones = [config.target, *config.other_targets]
    plans = {d.flight_plan for d in drones if d.flight_plan}
    if not plans:
        raise ConfigError("load", f"{str(path)!r}: the target has no flight_plan, so there is no path to edit")
    if len(plans) > 1:
        raise ConfigError("load", f"{str(path)!r}: the drones fly curves of {len(plans)} files {sorted(plans)}; "
                                  "the editor holds one flight plan")
    if any(not d.flight_plan for d in drones):
        raise ConfigError("load", f"{str(path)!r}: every drone needs a curve of the flight plan to be edited")
    plan_file = plans.pop()
    plan = read_flight_plan(plan_file)
    curves = [_curve(plan.curve(d.flight_plan_curve), dataclasses.replace(d, flight_plan=None, flight_plan_curve=1),
                     f"{plan_file}: curve {d.flight_plan_curve}") for d in drones]
    others = {k: v for k, v in raw.items() if k not in ("target", "other_targets", "radar")}
    return ScenarioDraft(curves=tuple(curves), radar=config.radar, points=_points_of(c.points_xy for c in curves),
                         env_options=others)


def _curve(world: np.ndarray, drone: TargetConfig, where: str) -> DrawnCurve:
    """A loaded curve: its heights as the ramp between its ends, or as they are when they are not one."""
    z = world[:, 2]
    ramp = altitude_ramp(float(z[0]), float(z[-1]), len(z))
    try:
        return DrawnCurve(points_xy=world[:, :2], altitude_initial=float(z[0]), altitude_final=float(z[-1]),
                          drone=drone, heights=None if np.allclose(z, ramp, rtol=0.0, atol=1e-6) else z)
    except ConfigError as err:
        raise ConfigError(f"load.{err.field}", f"{where}: {err.detail}") from None


def _points_of(curves: Iterable[np.ndarray]) -> int:
    """The points per curve a loaded plan was saved with (its longest curve's; at least 2)."""
    n = max(len(c) for c in curves)
    return int(min(max(n, 2), MAX_POINTS_PER_CURVE))


def _changed(values: dict[str, Any], defaults: dict[str, Any]) -> dict[str, Any]:
    """The entries of ``values`` that differ from ``defaults`` (a readable YAML)."""
    return {k: v for k, v in values.items() if k not in defaults or _plain(v) != _plain(defaults[k])}


def _plain(value: Any, where: str = "") -> Any:
    """YAML-safe plain data: tuples as lists, numpy numbers as Python ones; a non-finite number is
    refused, named by its key path."""
    if isinstance(value, Mapping):
        return {str(k): _plain(v, f"{where}.{k}" if where else str(k)) for k, v in value.items()}
    if isinstance(value, list | tuple | np.ndarray):
        return [_plain(v, f"{where}[{i}]") for i, v in enumerate(value)]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        raise ConfigError(where or "scenario", f"{value!r} cannot be saved; values must be finite")
    return value
