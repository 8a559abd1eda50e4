"""Frozen-dataclass configs that validate themselves and load from plain dicts / YAML.

Every package builds its configs on :class:`Config` so that a bad value anywhere gives the
same kind of error: a :class:`ConfigError` (a ``ValueError``) that names the field (with its
dotted path, e.g. ``target.payload.kind``), the value, and what is allowed. It lives in the
bottom package so that ``perception`` (which must not import the simulator) can use it too.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import numbers
import types
import typing
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, ClassVar, TypeVar

C = TypeVar("C", bound="Config")


class ConfigError(ValueError):
    """A configuration value is not allowed. ``field`` is the dotted path of the offender."""

    def __init__(self, field: str, message: str):
        self.field = field
        self.detail = message
        super().__init__(f"{field}: {message}")

    def under(self, parent: str) -> ConfigError:
        """The same error, with ``parent`` prefixed to the field path."""
        return ConfigError(f"{parent}.{self.field}" if parent else self.field, self.detail)


def option(
    default: Any = dataclasses.MISSING,
    *,
    choices: Sequence[Any] | None = None,
    ge: float | None = None,
    gt: float | None = None,
    le: float | None = None,
    lt: float | None = None,
    length: int | None = None,
    doc: str = "",
    convert: Any = None,
    default_factory: Any = dataclasses.MISSING,
) -> Any:
    """A dataclass field carrying its own validation rule.

    ``choices`` lists the allowed values; ``ge/gt/le/lt`` bound numbers (applied to every
    element of a tuple); ``length`` fixes a tuple's length; ``convert(field, value)`` maps
    user-friendly input (e.g. a colour name) to the stored value before the type checks.
    """
    meta = {"choices": tuple(choices) if choices is not None else None, "ge": ge, "gt": gt,
            "le": le, "lt": lt, "length": length, "doc": doc, "convert": convert}
    if default_factory is not dataclasses.MISSING:
        return dataclasses.field(default_factory=default_factory, metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def _describe_bounds(meta: Mapping[str, Any]) -> str:
    parts = []
    for key, sym in (("ge", ">="), ("gt", ">"), ("le", "<="), ("lt", "<")):
        if meta.get(key) is not None:
            parts.append(f"{sym} {meta[key]}")
    return " and ".join(parts)


def is_finite_number(value: Any) -> bool:
    """Whether ``value`` is a finite real number (Python's or numpy's; a bool is not one)."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value)


def _plain(value: Any) -> Any:
    """A numpy (or other library's) scalar number as the Python int / float it stands for; anything else as it is."""
    if isinstance(value, bool | int | float) or not isinstance(value, numbers.Real):
        return value
    return int(value) if isinstance(value, numbers.Integral) else float(value)


def _check_number(name: str, value: Any, meta: Mapping[str, Any]) -> None:
    value = _plain(value)
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(name, f"{value!r} is not a number")
    if not math.isfinite(value):
        raise ConfigError(name, f"{value!r} is not finite")
    ok = ((meta.get("ge") is None or value >= meta["ge"]) and (meta.get("gt") is None or value > meta["gt"])
          and (meta.get("le") is None or value <= meta["le"]) and (meta.get("lt") is None or value < meta["lt"]))
    if not ok:
        raise ConfigError(name, f"{value!r} is out of range; allowed: {_describe_bounds(meta)}")


def check_number(name: str, value: Any, *, ge: float | None = None, gt: float | None = None,
                 le: float | None = None, lt: float | None = None, integer: bool = False) -> None:
    """ConfigError naming ``name`` unless ``value`` is a finite number (an integer with ``integer``)
    within the bounds: the check of :func:`option` fields, for plain arguments."""
    value = _plain(value)
    if integer and (isinstance(value, bool) or not isinstance(value, int)):
        raise ConfigError(name, f"{value!r} is not an integer")
    _check_number(name, value, {"ge": ge, "gt": gt, "le": le, "lt": lt})


def check_output(name: str, path: str | Path, *, folder: bool) -> Path:
    """``path`` as a :class:`Path`, with its folder (``folder``: the path itself) created; ConfigError
    naming ``name`` when that cannot be done or when a folder is asked for and a file is there
    (or a file and a folder), so that a run fails before its work, not after it."""
    if not str(path).strip():
        raise ConfigError(name, f"{str(path)!r} is not allowed; give an output {'folder' if folder else 'file'}")
    path = Path(path)
    target = path if folder else path.parent
    if folder and path.is_file():
        raise ConfigError(name, f"{str(path)!r} is a file; expected a folder (new or existing)")
    if not folder and path.is_dir():
        raise ConfigError(name, f"{str(path)!r} is a folder; expected a file name")
    try:
        target.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise ConfigError(name, f"{str(target)!r} cannot be created ({err.strerror or err})") from None
    return path


def _strip_optional(tp: Any) -> tuple[Any, bool]:
    """(inner type, allows None) for ``X | None`` annotations."""
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        allows_none = len(args) < len(typing.get_args(tp))
        if len(args) == 1:
            return args[0], allows_none
        return tp, allows_none
    return tp, False


def _coerce(name: str, value: Any, tp: Any) -> Any:
    """Convert plain-data ``value`` (from YAML/JSON/kwargs) to the annotated type ``tp``."""
    inner, allows_none = _strip_optional(tp)
    value = _plain(value)
    if value is None:
        if allows_none:
            return None
        raise ConfigError(name, "None is not allowed")
    if isinstance(inner, type) and issubclass(inner, Config):
        if isinstance(value, inner):
            return value
        if isinstance(value, str) and inner.presets():
            return inner.preset(value, field=name)
        if isinstance(value, Mapping):
            return inner.from_dict(value, path=name)
        allowed = f"a mapping of {inner.__name__} fields"
        if inner.presets():
            allowed += f" or one of the presets {sorted(inner.presets())}"
        raise ConfigError(name, f"{value!r} is not allowed; expected {allowed}")
    origin = typing.get_origin(inner)
    if origin is tuple:
        if isinstance(value, str | bytes) or not isinstance(value, Sequence | tuple):
            raise ConfigError(name, f"{value!r} is not a sequence")
        args = typing.get_args(inner)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(f"{name}[{i}]", v, args[0]) for i, v in enumerate(value))
        if len(args) != len(value):
            raise ConfigError(name, f"{value!r} has {len(value)} elements; expected {len(args)}")
        return tuple(_coerce(f"{name}[{i}]", v, a) for i, (v, a) in enumerate(zip(value, args, strict=True)))
    if inner is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(name, f"{value!r} is not a number")
        return float(value)
    if inner is int:
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer():
                return int(value)
            raise ConfigError(name, f"{value!r} is not an integer")
        return value
    if inner is bool:
        if not isinstance(value, bool):
            raise ConfigError(name, f"{value!r} is not a boolean (true/false)")
        return value
    if inner is str:
        if not isinstance(value, str):
            raise ConfigError(name, f"{value!r} is not a string")
        return value
    return value


def _deep_merge(base: Mapping[str, Any], override: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` updated by ``override``; nested mappings merge key by key instead of replacing."""
    out = dict(base)
    for key, value in override.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = _deep_merge(out[key], value)
        else:
            out[key] = value
    return out


class Config:
    """Mixin for frozen dataclasses: validation on construction, ``from_dict``, presets.

    Subclasses are declared ``@dataclass(frozen=True)`` and use :func:`option` for fields
    with rules. A subclass may define ``PRESETS: dict[str, dict]`` (named parameter sets)
    and override :meth:`validate` for cross-field rules.
    """

    PRESETS: ClassVar[Mapping[str, Mapping[str, Any]]] = {}

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            value = getattr(self, f.name)
            meta = f.metadata
            items = value if isinstance(value, tuple) else (value,)
            if any(_plain(v) is not v for v in items):  # numpy scalars stored as Python numbers
                value = tuple(_plain(v) for v in value) if isinstance(value, tuple) else _plain(value)
                object.__setattr__(self, f.name, value)
            if meta.get("convert") is not None:  # direct construction gets the same conversion
                value = meta["convert"](f.name, value)
                object.__setattr__(self, f.name, value)
            choices = meta.get("choices")
            if choices is not None and value not in choices:
                close = difflib.get_close_matches(str(value), [str(c) for c in choices], n=1)
                hint = f" (did you mean {close[0]!r}?)" if close else ""
                raise ConfigError(f.name, f"{value!r} is not allowed; choose one of {list(choices)}{hint}")
            length = meta.get("length")
            if length is not None and (not isinstance(value, tuple) or len(value) != length):
                raise ConfigError(f.name, f"{value!r} must have exactly {length} elements")
            if any(meta.get(k) is not None for k in ("ge", "gt", "le", "lt")) and value is not None:
                for i, v in enumerate(value if isinstance(value, tuple) else (value,)):
                    _check_number(f.name if not isinstance(value, tuple) else f"{f.name}[{i}]", v, meta)
        self.validate()

    def validate(self) -> None:
        """Cross-field checks; raise :class:`ConfigError`. Default: nothing."""

    @classmethod
    def field_names(cls) -> list[str]:
        return [f.name for f in dataclasses.fields(cls)]  # type: ignore[arg-type]

    @classmethod
    def presets(cls) -> Mapping[str, Mapping[str, Any]]:
        return cls.PRESETS

    @classmethod
    def preset(cls: type[C], name: str, field: str = "preset") -> C:
        """The named parameter set, validated."""
        if name not in cls.PRESETS:
            close = difflib.get_close_matches(name, list(cls.PRESETS), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ConfigError(field, f"{name!r} is not a known preset; choose one of {sorted(cls.PRESETS)}{hint}")
        return cls.from_dict(cls.PRESETS[name], path=field)

    @classmethod
    def from_dict(cls: type[C], data: Mapping[str, Any] | None, path: str = "") -> C:
        """Build from plain data, checking names, types and ranges.

        A ``preset`` key (when the class has presets) starts from that preset and overrides
        the other keys. Unknown keys raise :class:`ConfigError` listing the allowed names.
        """
        data = dict(data or {})
        if not isinstance(data, dict):
            raise ConfigError(path or cls.__name__, f"{data!r} is not a mapping")
        if "preset" in data and cls.PRESETS:
            name = data.pop("preset")
            if not isinstance(name, str) or name not in cls.PRESETS:
                cls.preset(str(name), field=f"{path}.preset" if path else "preset")
            data = _deep_merge(cls.PRESETS[name], data)
        hints = typing.get_type_hints(cls)
        fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
        names = list(fields)
        kwargs = {}
        for key, value in data.items():
            full = f"{path}.{key}" if path else str(key)
            if key not in names:
                close = difflib.get_close_matches(str(key), names, n=1)
                hint = f" (did you mean {close[0]!r}?)" if close else ""
                raise ConfigError(full, f"unknown option{hint}; allowed: {names}")
            convert = fields[key].metadata.get("convert")
            if convert is not None:
                value = convert(full, value)
            kwargs[key] = _coerce(full, value, hints[key])
        try:
            return cls(**kwargs)
        except ConfigError as err:
            raise err.under(path) from None

    def to_dict(self) -> dict[str, Any]:
        """Plain-data form (round-trips through :meth:`from_dict`)."""
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            v = getattr(self, f.name)
            if isinstance(v, Config):
                v = v.to_dict()
            elif isinstance(v, tuple):
                v = [x.to_dict() if isinstance(x, Config) else x for x in v]
            out[f.name] = v
        return out

    def replace(self: C, **changes: Any) -> C:
        """A copy with ``changes`` applied (validated)."""
        return dataclasses.replace(self, **changes)  # type: ignore[type-var]
