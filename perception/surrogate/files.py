"""An :class:`~perception.surrogate.ErrorModel` as JSON: written by ``save``, read back with every
field checked (a ValueError names the file, the field, the value and what is allowed)."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from perception.surrogate.model import QUANTILES, Correlation, ErrorModel, WidthBin
from perception.types import DRONE_TYPES

FORMAT = "cuav-surrogate-error-model/1"
_QUANTILE_FIELDS = ("log_ratio", "prob_loaded", "prob_unloaded")
_AIM_FIELDS = ("aim_u", "aim_v")
_TOP_KEYS = {"format", "frame_interval_s", "quantiles", "range_correlation", "payload_correlation",
             "aim_correlation", "bins", "by_type", "meta"}
_BIN_KEYS = {"width_px", "n", "sigma_log", *_QUANTILE_FIELDS, *_AIM_FIELDS}
_LIMIT = {"log_ratio": 5.0, "aim_u": 10.0, "aim_v": 10.0}  # |ln ratio| <= 5 (x150); aim within 10 box widths


def _number(v: Any) -> float | None:
    """``v`` as a finite float, None if it is not a finite number (a huge JSON integer included)."""
    if isinstance(v, bool) or not isinstance(v, int | float):
        return None
    try:
        x = float(v)
    except OverflowError:
        return None
    return x if math.isfinite(x) else None


def _bin_to_dict(b: WidthBin) -> dict[str, Any]:
    out = {"width_px": b.width_px, "n": b.n, "log_ratio": list(b.log_ratio), "sigma_log": b.sigma_log,
           "prob_loaded": list(b.prob_loaded), "prob_unloaded": list(b.prob_unloaded)}
    for key in _AIM_FIELDS:
        if getattr(b, key) is not None:
            out[key] = list(getattr(b, key))
    return out


def model_to_dict(model: ErrorModel) -> dict[str, Any]:
    out: dict[str, Any] = {"format": FORMAT, "frame_interval_s": model.frame_interval_s, "quantiles": list(QUANTILES)}
    for name in ("range_correlation", "payload_correlation", "aim_correlation"):
        c = getattr(model, name)
        if c is not None:
            out[name] = {"persistent": c.persistent, "rho": c.rho}
    out["bins"] = [_bin_to_dict(b) for b in model.bins]
    out["by_type"] = {k: [_bin_to_dict(b) for b in v] for k, v in model.by_type.items()}
    out["meta"] = dict(model.meta)
    return out


class _Reader:
    def __init__(self, source: str):
        self.source = source

    def bad(self, name: str, value: Any, allowed: str) -> ValueError:
        return ValueError(f"{self.source}: {name}: {value!r} is not allowed; expected {allowed}")

    def correlation(self, name: str, v: Any) -> Correlation:
        if not isinstance(v, Mapping) or set(v) != {"persistent", "rho"}:
            raise self.bad(name, v, "a mapping of 'persistent' and 'rho'")
        for key, hi in (("persistent", 1.0), ("rho", 0.9999)):
            x = _number(v[key])
            if x is None or not 0.0 <= x <= hi:
                raise self.bad(f"{name}.{key}", v[key], f"a number in [0, {hi}]")
        return Correlation(float(v["persistent"]), float(v["rho"]))

    def quantiles(self, name: str, q: Any, lo: float, hi: float) -> tuple[float, ...]:
        values = [_number(v) for v in q] if isinstance(q, list) else []
        ok = (len(values) == len(QUANTILES) and all(v is not None and lo <= v <= hi for v in values)
              and all(a <= c for a, c in zip(values, values[1:], strict=False)))  # type: ignore[operator]
        if not ok:
            raise self.bad(name, q, f"{len(QUANTILES)} non-decreasing quantiles in [{lo:g}, {hi:g}]")
        return tuple(float(v) for v in values)  # type: ignore[arg-type]

    def bins(self, name: str, raw: Any, aim: bool) -> tuple[WidthBin, ...]:
        if not isinstance(raw, list) or not raw:
            raise self.bad(name, raw, "a non-empty list of width bins")
        out: list[WidthBin] = []
        for k, b in enumerate(raw):
            at = f"{name}[{k}]"
            if not isinstance(b, Mapping):
                raise self.bad(at, b, "a mapping")
            unknown = sorted(set(b) - _BIN_KEYS)
            if unknown:
                raise self.bad(f"{at}.{unknown[0]}", b[unknown[0]], f"one of the keys {sorted(_BIN_KEYS)}")
            keys = _QUANTILE_FIELDS + (_AIM_FIELDS if aim else ())
            q = {key: self.quantiles(f"{at}.{key}", b.get(key), -_LIMIT.get(key, 0.0), _LIMIT.get(key, 1.0))
                 for key in keys}
            for key, hi in (("width_px", 1e5), ("sigma_log", 5.0)):
                v = _number(b.get(key))
                if v is None or not 0 < v <= hi:
                    raise self.bad(f"{at}.{key}", b.get(key), f"a number in (0, {hi:g}]")
            if out and b["width_px"] <= out[-1].width_px:
                raise self.bad(f"{at}.width_px", b["width_px"], f"more than the bin before ({out[-1].width_px})")
            n = b.get("n")
            if isinstance(n, bool) or not isinstance(n, int) or n < 1:
                raise self.bad(f"{at}.n", n, "a whole number >= 1")
            out.append(WidthBin(float(b["width_px"]), n, sigma_log=float(b["sigma_log"]), **q))
        return tuple(out)


def model_from_dict(data: Any, source: str = "error model") -> ErrorModel:
    """An :class:`ErrorModel` from :func:`model_to_dict`'s form; ValueError naming the bad field otherwise."""
    r = _Reader(source)
    if not isinstance(data, Mapping) or data.get("format") != FORMAT:
        got = data.get("format") if isinstance(data, Mapping) else type(data).__name__
        raise r.bad("format", got, f"{FORMAT!r} (a file written by ErrorModel.save)")
    unknown = sorted(set(data) - _TOP_KEYS)
    if unknown:
        raise r.bad(unknown[0], data[unknown[0]], f"one of the keys {sorted(_TOP_KEYS)}")
    if not isinstance(data.get("quantiles"), list) or list(data["quantiles"]) != list(QUANTILES):
        raise r.bad("quantiles", data.get("quantiles"), f"the {len(QUANTILES)} levels 0, 0.025, ..., 1")
    range_c = r.correlation("range_correlation", data.get("range_correlation"))
    payload_c = r.correlation("payload_correlation", data.get("payload_correlation"))
    aim_c = r.correlation("aim_correlation", data["aim_correlation"]) if "aim_correlation" in data else None
    dt = data.get("frame_interval_s")
    if isinstance(dt, bool) or not isinstance(dt, int | float) or not 0.0 < dt <= 1.0:
        raise r.bad("frame_interval_s", dt, "a frame interval in (0, 1] s")
    bins = r.bins("bins", data.get("bins"), aim_c is not None)
    by_type_raw = data.get("by_type", {})
    if not isinstance(by_type_raw, Mapping):
        raise r.bad("by_type", by_type_raw, "a mapping of drone type to width bins")
    for k in by_type_raw:
        if k not in DRONE_TYPES:
            raise r.bad("by_type", k, f"drone types from {list(DRONE_TYPES)}")
    by_type = {str(k): r.bins(f"by_type.{k}", v, aim_c is not None) for k, v in by_type_raw.items()}
    meta = data.get("meta", {})
    if not isinstance(meta, Mapping):
        raise r.bad("meta", meta, "a mapping")
    return ErrorModel(bins, range_c, payload_c, float(dt), dict(meta), aim_c, by_type)


def save_model(model: ErrorModel, path: str | Path) -> None:
    Path(path).write_text(json.dumps(model_to_dict(model), indent=1) + "\n", encoding="utf-8")


def load_model(path: str | Path) -> ErrorModel:
    """Read a file written by :func:`save_model`; ValueError naming the file and the field on anything else."""
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"error model: {str(p)!r} is not a file")
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise ValueError(f"error model: {str(p)!r} is not a JSON error model ({err})") from None
    return model_from_dict(data, source=str(p))
