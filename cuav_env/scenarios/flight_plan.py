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

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from perception.validation import ConfigError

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
    """File (X north, Y east, Z down) -> world (x east, y north, z up)."""
    p = np.asarray(points, dtype=float)
    return np.stack([p[:, 1], p[:, 0], -p[:, 2]], axis=1)


def world_to_ned(points: np.ndarray) -> np.ndarray:
    """World (x east, y north, z up) -> file (X north, Y east, Z down)."""
    p = np.asarray(points, dtype=float)
    return np.stack([p[:, 1], p[:, 0], -p[:, 2]], axis=1)


def read_flight_plan(path: str | Path) -> FlightPlan:
    """Parse a ``flight_plan.txt``; the curves come back in the world frame.

    A curve needs at least one point; ids are integers and appear once. Errors (ConfigError,
    field ``flight_plan``) give the file, the line number and what was expected."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError("flight_plan", f"{str(path)!r} is not a file")
    curves: dict[int, list[tuple[float, float, float]]] = {}
    current: int | None = None
    count = 0
    with open(path, encoding="utf-8", errors="replace") as fh:
        for number, line in enumerate(fh, start=1):
            if not line.strip():
                continue
            where = f"{str(path)!r} line {number}"
            m = _CURVE.match(line)
            if m:
                try:
                    current = int(m.group(1))
                except ValueError:
                    raise ConfigError("flight_plan", f"{where}: curve id {m.group(1)!r} is not an integer") from None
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
            try:
                xyz = tuple(float(v) for v in m.groups())
            except ValueError:
                raise ConfigError("flight_plan", f"{where}: {line.strip()[:80]!r} has a value that is not a "
                                  "number") from None
            if not all(math.isfinite(v) for v in xyz):
                raise ConfigError("flight_plan", f"{where}: {line.strip()[:80]!r} is not finite")
            curves[current].append(xyz)  # type: ignore[arg-type]
            count += 1
            if count > MAX_POINTS:
                raise ConfigError("flight_plan", f"{str(path)!r}: more than {MAX_POINTS} points; not a flight plan")
    if not curves:
        raise ConfigError("flight_plan", f"{str(path)!r} holds no 'Curve ID: N' block")
    empty = [cid for cid, pts in curves.items() if not pts]
    if empty:
        raise ConfigError("flight_plan", f"{str(path)!r}: curve(s) {empty} have no points")
    return FlightPlan({cid: ned_to_world(np.array(pts)) for cid, pts in curves.items()})


def resample(points: np.ndarray, n: int) -> np.ndarray:
    """``n`` points equally spaced along the polyline's length (its ends kept)."""
    p = np.asarray(points, dtype=float)
    if n < 1:
        raise ConfigError("points", f"{n!r} is not allowed; expected >= 1")
    if len(p) == 1 or n == 1:
        return np.repeat(p[:1], n, axis=0)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    if s[-1] == 0.0:
        return np.repeat(p[:1], n, axis=0)
    t = np.linspace(0.0, s[-1], n)
    return np.stack([np.interp(t, s, p[:, k]) for k in range(3)], axis=1)


def altitude_ramp(altitude_initial: float, altitude_final: float, n: int) -> np.ndarray:
    """The editor's altitude profile: Alt_k = Alt_init + k (Alt_final - Alt_init) / (N - 1), k = 0..N-1."""
    if n == 1:
        return np.array([float(altitude_initial)])
    k = np.arange(n, dtype=float)
    return altitude_initial + k * (altitude_final - altitude_initial) / (n - 1)


def write_flight_plan(path: str | Path, curves: Mapping[int, np.ndarray], points: int | None = None) -> Path:
    """Write world-frame curves as a ``flight_plan.txt``, every curve resampled to ``points``
    points (default: the longest curve's count), as the editor saves them."""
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
    lines = []
    for cid, a in arrays.items():
        lines.append(f"Curve ID: {cid}")
        for x, y, z in world_to_ned(resample(a, n)):
            lines.append(f"X: {float(x)!r}, Y: {float(y)!r}, Z: {float(z)!r}")
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path
