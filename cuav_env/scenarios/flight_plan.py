"""``flight_plan.txt``: the published scenario editor's file of drawn drone paths (SPEC §6).

The file holds one block per curve::

    Curve ID: 1
    X: 200.99009900990097, Y: 57.92079207920793, Z: -1.0
    X: 200.0, Y: 58.415841584158414, Z: -1.0416666666666667
    Curve ID: 2
    ...

in metres, NED-style as in AirSim: X north, Y east, Z *down* (so a point 30 m up has Z = -30).
In this simulator's world frame (ENU, ``docs/conventions.md``) that point is (x, y, z) = (Y, X, -Z).
The editor resamples every curve to the same number of points; :func:`write_flight_plan` does too.
Reading never executes anything: the file is parsed line by line, and a bad line is named by its
number.
"""

from __future__ import annotations

import functools
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from perception.validation import ConfigError, check_number

_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_CURVE = re.compile(r"^\s*Curve ID:\s*(\S+)\s*$")
_POINT = re.compile(r"^\s*X:\s*(\S+?)\s*,\s*Y:\s*(\S+?)\s*,\s*Z:\s*(\S+?)\s*$")
MAX_POINTS = 1_000_000
"""The most points a file may hold (all curves): a guard against reading something that is not a plan."""


@dataclass(frozen=True, eq=False)
class FlightPlan:
    """Curves by id, each an (N, 3) array in the *world* frame (ENU: x east, y north, z up; m)."""

    curves: dict[int, np.ndarray]

    def curve(self, curve_id: int) -> np.ndarray:
        """The world-frame points of one curve (ConfigError naming the ids there are)."""
        if curve_id not in self.curves:
            raise ConfigError("flight_plan_curve",
                              f"{curve_id!r} is not in the plan; its curves: {sorted(self.curves)}")
        return self.curves[curve_id]


def ned_to_world(points: np.ndarray) -> np.ndarray:
    """File (X north, Y east, Z down) -> world (x east, y north, z up): (Y, X, -Z)."""
    p = np.asarray(points, dtype=float)
    return np.stack([p[:, 1], p[:, 0], -p[:, 2]], axis=1)


world_to_ned = ned_to_world
"""World (x east, y north, z up) -> file (X north, Y east, Z down): the same swap, its own inverse."""


def read_flight_plan(path: str | Path) -> FlightPlan:
    """Parse a ``flight_plan.txt``; the curves come back in the world frame.

    A curve needs at least one point; ids are non-negative integers and appear once; values are
    plain decimal numbers. Errors (ConfigError, field ``flight_plan``) give the file, the line
    number and what was expected. A file is parsed once per version (path, size, modification time)."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError("flight_plan", f"{str(path)!r} is not a file")
    stat = path.stat()
    return _read_cached(str(path.resolve()), stat.st_size, stat.st_mtime_ns, str(path))


@functools.lru_cache(maxsize=16)
def _read_cached(resolved: str, size: int, mtime_ns: int, shown: str) -> FlightPlan:
    curves: dict[int, list[tuple[float, float, float]]] = {}
    current: int | None = None
    count = 0
    with open(resolved, encoding="utf-8-sig", errors="replace") as fh:  # -sig: a Windows editor's BOM
        for number, line in enumerate(fh, start=1):
            if not line.strip():
                continue
            where = f"{shown!r} line {number}"
            m = _CURVE.match(line)
            if m:
                if not m.group(1).isdigit():
                    raise ConfigError("flight_plan", f"{where}: curve id {m.group(1)!r} is not a non-negative "
                                      "integer")
                current = int(m.group(1))
                if current in curves:
                    raise ConfigError("flight_plan", f"{where}: curve id {current} appears twice")
                curves[current] = []
                continue
            m = _POINT.match(line)
            if not m:
                raise ConfigError("flight_plan", f"{where}: {line.strip()[:80]!r} is neither 'Curve ID: N' nor "
                                  "'X: x, Y: y, Z: z'")
            if current is None:
                raise ConfigError("flight_plan", f"{where}: a point before the first 'Curve ID: N' line")
            if not all(re.fullmatch(_NUMBER, v) for v in m.groups()):
                raise ConfigError("flight_plan", f"{where}: {line.strip()[:80]!r} has a value that is not a plain "
                                  "decimal number")
            xyz = tuple(float(v) for v in m.groups())
            if not all(math.isfinite(v) for v in xyz):
                raise ConfigError("flight_plan", f"{where}: {line.strip()[:80]!r} is not finite")
            curves[current].append(xyz)  # type: ignore[arg-type]
            count += 1
            if count > MAX_POINTS:
                raise ConfigError("flight_plan", f"{shown!r}: more than {MAX_POINTS} points; not a flight plan")
    if not curves:
        raise ConfigError("flight_plan", f"{shown!r} holds no 'Curve ID: N' block")
    empty = [cid for cid, pts in curves.items() if not pts]
    if empty:
        raise ConfigError("flight_plan", f"{shown!r}: curve(s) {empty} have no points")
    plan = FlightPlan({cid: ned_to_world(np.array(pts)) for cid, pts in curves.items()})
    for a in plan.curves.values():
        a.setflags(write=False)  # shared by every reader of this file version
    return plan


def resample(points: np.ndarray, n: int) -> np.ndarray:
    """``n`` points equally spaced along the polyline's length (its ends kept; corners between
    the new points are cut, as linear resampling does)."""
    p = np.asarray(points, dtype=float)
    check_number("points", n, ge=1, integer=True)
    if len(p) == 1 or n == 1:
        return np.repeat(p[:1], n, axis=0)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    if s[-1] == 0.0:
        return np.repeat(p[:1], n, axis=0)
    t = np.linspace(0.0, s[-1], n)
    return np.stack([np.interp(t, s, p[:, k]) for k in range(3)], axis=1)


def altitude_ramp(altitude_initial: float, altitude_final: float, n: int) -> np.ndarray:
    """The editor's altitude profile: Alt_k = Alt_init + k (Alt_final - Alt_init) / (N - 1), k = 0..N-1."""
    check_number("n", n, ge=1, integer=True)
    if n == 1:
        return np.array([float(altitude_initial)])
    k = np.arange(n, dtype=float)
    return altitude_initial + k * (altitude_final - altitude_initial) / (n - 1)


def write_flight_plan(path: str | Path, curves: Mapping[int, np.ndarray], points: int | None = None) -> Path:
    """Write world-frame curves as a ``flight_plan.txt``, every curve resampled to ``points``
    points (default: the longest curve's count), as the editor saves them; a curve that already
    has that many points is written as it is."""
    if points is not None:
        check_number("points", points, ge=1, integer=True)
    if not curves:
        raise ConfigError("curves", "{} is not allowed; give at least one curve")
    arrays = {}
    for cid, pts in curves.items():
        if isinstance(cid, bool) or not isinstance(cid, int | np.integer):
            raise ConfigError("curves", f"curve id {cid!r} is not an integer")
        a = np.asarray(pts, dtype=float)
        if a.ndim != 2 or a.shape[1] != 3 or len(a) == 0 or not np.isfinite(a).all():
            raise ConfigError(f"curves.{cid}", f"shape {a.shape} is not allowed; expected finite (N >= 1, 3) points")
        arrays[int(cid)] = a
    n = points if points is not None else max(len(a) for a in arrays.values())
    path = Path(path)
    if not path.parent.is_dir():
        raise ConfigError("path", f"{str(path)!r}: its folder does not exist")
    lines = []
    for cid, a in arrays.items():
        if cid < 0:
            raise ConfigError("curves", f"curve id {cid} is not allowed; ids are non-negative integers")
        lines.append(f"Curve ID: {cid}")
        for x, y, z in world_to_ned(a if len(a) == n else resample(a, n)):
            lines.append(f"X: {float(x)!r}, Y: {float(y)!r}, Z: {float(z)!r}")
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path
