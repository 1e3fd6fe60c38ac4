"""One strict schema mechanism for every file kinodyn reads — experiment, robot preset and sweep
files: a TOML table is read into a frozen dataclass (:func:`build_table`) whose field types say
what each key holds. An unknown key, a wrong type or a bad value raises
:class:`~kinodyn.errors.ConfigError` naming the key (dotted from the file's top), what was
received, and the valid keys.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from typing import Any, Literal

from ..errors import ConfigError


def _type_name(tp: Any) -> str:
    origin = typing.get_origin(tp)
    if origin is Literal:
        return " | ".join(repr(a) for a in typing.get_args(tp))
    if origin is dict:
        return f"a table of {_type_name(typing.get_args(tp)[1])}"
    if origin is tuple:
        args = typing.get_args(tp)
        inner = _type_name(args[0])
        return f"list of {inner}" if args[-1] is Ellipsis else f"list of {len(args)} {inner}"
    return getattr(tp, "__name__", str(tp))


def coerce(key: str, value: Any, tp: Any) -> Any:
    """``value`` (from a TOML file, under ``key``) as the type ``tp`` says, or
    :class:`ConfigError` naming the key, the expected type and what was received."""
    origin = typing.get_origin(tp)
    bad = ConfigError(f"{key}: expected {_type_name(tp)}, received {value!r}"[:300])
    if origin is Literal:
        if value not in typing.get_args(tp):
            raise bad
        return value
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise bad
        args = typing.get_args(tp)
        if args[-1] is Ellipsis:
            return tuple(coerce(f"{key}[{i}]", v, args[0]) for i, v in enumerate(value))
        if len(value) != len(args):
            raise bad
        return tuple(coerce(f"{key}[{i}]", v, a) for i, (v, a) in enumerate(zip(value, args)))
    if origin is dict:
        if not isinstance(value, dict):
            raise ConfigError(f"{key}: expected a table, received {value!r}"[:300])
        _, inner = typing.get_args(tp)
        return {k: coerce(f"{key}.{k}", v, inner) for k, v in value.items()}
    if tp is Any:
        return value
    if origin in (typing.Union, types.UnionType):
        for a in typing.get_args(tp):
            try:
                return coerce(key, value, a)
            except ConfigError:
                continue
        raise bad
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise bad
        if value != value or value in (float("inf"), float("-inf")):
            raise ConfigError(f"{key}: expected a finite number, received {value}")
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise bad
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise bad
        return value
    if tp is str:
        if not isinstance(value, str):
            raise bad
        return value
    if tp is type(None):
        if value is not None:
            raise bad
        return value
    if dataclasses.is_dataclass(tp):
        return build_table(tp, value, key)
    return value


def build_table(cls: Any, data: Any, prefix: str = "") -> Any:
    """An instance of the frozen dataclass ``cls`` from the TOML table ``data``, every value
    checked against its field's type (nested dataclasses, lists, tables, literals, unions);
    ``prefix`` names the table in messages (``"plant"``: ``plant.joint_damping: ...``).

    Raises:
        ConfigError: not a table, an unknown or missing key, or a value of the wrong type.
    """
    where = f"{prefix}: " if prefix else ""
    if not isinstance(data, dict):
        raise ConfigError(f"{where}expected a table, received {data!r}"[:300])
    if typing.get_origin(cls) is not None or not dataclasses.is_dataclass(cls):
        raise TypeError(f"build_table reads into a dataclass, not {cls!r}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ConfigError(
            f"{where}unknown key{'s' if len(unknown) > 1 else ''} {', '.join(map(repr, unknown))}; "
            f"valid keys: {', '.join(sorted(fields))}"
        )
    kwargs = {}
    for name, value in data.items():
        kwargs[name] = coerce(f"{prefix}.{name}" if prefix else name, value, hints[name])
    missing = [
        n
        for n, f in fields.items()
        if n not in kwargs
        and f.default is dataclasses.MISSING
        and f.default_factory is dataclasses.MISSING
    ]
    if missing:
        raise ConfigError(f"{where}missing required key(s) {missing}")
    return typing.cast(Any, cls)(**kwargs)
