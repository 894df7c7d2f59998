"""The configuration machinery: schema fields, the validator, YAML reading, and typed sections.

A section of ``config.yaml`` is a frozen dataclass whose fields are :func:`spec` fields (default, range or
choices, fixed list length, description). :func:`build_dataclass` checks a YAML mapping against such a
dataclass; every failure is one :class:`ConfigError` line naming the file, the key, the value and what is
allowed. Sections that choose an implementation (the devices, the decision makers) carry a ``type:``;
:func:`build_typed` picks the dataclass of that type from a table, and :func:`builder_of` finds the
function its ``BACKEND = "module:function"`` names, imported only when used. Settings made in code are
checked against the same fields by :func:`check_fields`, and :func:`spec_of` repeats another class's field for
options that share its keys without inheriting them (each default and range written once).

This is the lowest layer: it imports nothing of gws.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
import math
import types
import typing
from collections.abc import Callable, Mapping
from dataclasses import field
from pathlib import Path
from typing import Any

import yaml


class ConfigError(ValueError):
    """A configuration file is missing, unreadable, or breaks the schema."""

    def __init__(self, file: str | Path, key: str, value: Any, expected: str, problem: str = "") -> None:
        self.file, self.key, self.value, self.expected, self.problem = str(file), key, value, expected, problem
        what = f" {problem}" if problem else ""
        where = f"{key} = {value!r}" if key else repr(value)
        super().__init__(f"{self.file}: {where}{what}: expected {expected}")


def spec(default: Any = dataclasses.MISSING, *, lo: float | None = None, hi: float | None = None,
         choices: tuple[str, ...] | None = None, length: int | None = None, doc: str = "") -> Any:
    """A schema field: its default, the allowed range or choices, a fixed list length, a description."""
    meta = {"lo": lo, "hi": hi, "choices": choices, "length": length, "doc": doc}
    if isinstance(default, list):
        return field(default_factory=functools.partial(list, default), metadata=meta)
    return field(default=default, metadata=meta)


def spec_of(cls: type, name: str, **changes: Any) -> Any:
    """The :func:`spec` field ``name`` of the dataclass ``cls`` again (its default, range, choices, length and
    doc), with ``changes`` (``doc=``, or ``default=`` where this type's differs): options that share another
    type's keys without inheriting from it write each default and range once."""
    f = next(f for f in dataclasses.fields(cls) if f.name == name)
    default = f.default if f.default_factory is dataclasses.MISSING else f.default_factory()
    meta = {**f.metadata, "default": default, **changes}
    return spec(meta.pop("default"), **meta)


SourceOf = Callable[[str], str]
"""A function from a dotted key (``arm.speed``) to the file its value came from."""


def read_yaml(path: str | Path) -> dict[str, Any]:
    """Reads a YAML mapping, turning every failure into a :class:`ConfigError` naming the file."""
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise ConfigError(path, "", str(path), "an existing YAML file", "does not exist") from None
    except OSError as e:
        raise ConfigError(path, "", str(path), "a readable YAML file", f"cannot be read ({e.strerror})") from e
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(e, "problem", None)
        why = f" ({problem})" if problem else ""
        raise ConfigError(path, "", "<file>", "valid YAML", f"is not valid YAML{at}{why}") from e
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(path, "", type(data).__name__, "a mapping of section names to sections",
                          "is not a mapping")
    return data


def build_typed(kinds: Mapping[str, type], raw: dict[str, Any], prefix: str, src: str | SourceOf, *,
                what: str = "type") -> Any:
    """A section with a ``type:`` key: the dataclass ``kinds[type]`` built from ``raw`` (validated), or a
    :class:`ConfigError` naming the type and the known ones."""
    where = src if callable(src) else (lambda _key, s=src: str(s))
    type_name = raw.get("type")
    if type_name not in kinds:
        raise ConfigError(where(f"{prefix}.type"), f"{prefix}.type", type_name, f"one of {', '.join(sorted(kinds))}",
                          f"is not a known {what}")
    return build_dataclass(kinds[type_name], raw, prefix, where)


def builder_of(options: Any) -> Callable[..., Any]:
    """The function named by the options dataclass's ``BACKEND = "module:function"``, imported now."""
    path = getattr(type(options), "BACKEND", None)
    if not path or ":" not in path:
        raise TypeError(f"{type(options).__name__} names no BACKEND = 'module:function'")
    module, name = path.split(":", 1)
    return getattr(importlib.import_module(module), name)


def build_dataclass(cls: type, raw: dict[str, Any], prefix: str, src: Any) -> Any:
    """Validates ``raw`` against the dataclass ``cls`` and returns an instance.

    ``src`` is a file name or a function from a dotted key to the file it came from."""
    where = src if callable(src) else (lambda _key, s=src: str(s))
    hints = typing.get_type_hints(cls)
    known = {f.name: f for f in dataclasses.fields(cls)}
    for key in raw:
        if key not in known:
            dotted = f"{prefix}.{key}" if prefix else str(key)
            raise ConfigError(where(dotted), dotted, raw[key], f"one of the keys {', '.join(known)}",
                              "is an unknown key")
    values = {}
    for name, f in known.items():
        dotted = f"{prefix}.{name}" if prefix else name
        if name not in raw:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise ConfigError(where(prefix or name), dotted, None, "a value", "is missing")
            continue
        values[name] = _check(raw[name], hints[name], f.metadata, dotted, where(dotted))
    try:
        return cls(**values)
    except ConfigError as e:  # a rule across keys (the dataclass's __post_init__): name the key's file
        if e.file:
            raise
        raise ConfigError(where(e.key), e.key, e.value, e.expected, e.problem) from None


def check_fields(obj: Any, prefix: str) -> None:
    """Checks a section's dataclass made in code (tests, benchmarks: no YAML) as :func:`build_dataclass` checks
    a mapping: each :func:`spec` field's value against its type, range, choices and length, raising the same
    :class:`ConfigError` (with no file: :func:`build_dataclass` names it when it built the instance). A
    ``__post_init__`` calls it, so that settings made in code meet the schema's ranges and no second check
    is needed."""
    hints = typing.get_type_hints(type(obj))
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if f.metadata and not dataclasses.is_dataclass(value):
            _check(value, hints[f.name], f.metadata, f"{prefix}.{f.name}" if prefix else f.name, "")


def _check(value: Any, hint: Any, meta: Any, key: str, file: str) -> Any:
    meta = dict(meta)
    origin = typing.get_origin(hint)
    if origin in (types.UnionType, typing.Union):
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        if value is None:
            return None
        hint, origin = args[0], typing.get_origin(args[0])
    if dataclasses.is_dataclass(hint):
        if not isinstance(value, dict):
            raise ConfigError(file, key, value, "a mapping", "is not a mapping")
        return build_dataclass(typing.cast(type, hint), value, key, file)
    if origin is list:
        (item,) = typing.get_args(hint)
        n = meta.get("length")
        if not isinstance(value, list) or (n is not None and len(value) != n):
            size = f"{n} " if n is not None else ""
            raise ConfigError(file, key, value, f"a list of {size}{_type_name(item)}s", "has the wrong shape")
        return [_check(v, item, meta, f"{key}[{i}]", file) for i, v in enumerate(value)]
    if hint is bool:
        if not isinstance(value, bool):
            raise ConfigError(file, key, value, "true or false", "has the wrong type")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(file, key, value, f"an integer{_range_text(meta)}", "has the wrong type")
        _check_range(value, meta, key, file, "an integer")
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
            raise ConfigError(file, key, value, f"a number{_range_text(meta)}", "has the wrong type")
        _check_range(value, meta, key, file, "a number")
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            raise ConfigError(file, key, value, "a string", "has the wrong type")
        choices = meta.get("choices")
        if choices and value not in choices:
            raise ConfigError(file, key, value, f"one of {', '.join(choices)}", "is not allowed")
        return value
    raise TypeError(f"schema field {key} has an unsupported type {hint!r}")


def _type_name(hint: Any) -> str:
    return {float: "number", int: "integer", str: "string", bool: "boolean"}.get(hint, str(hint))


def _range_text(meta: dict) -> str:
    lo, hi = meta.get("lo"), meta.get("hi")
    if lo is not None and hi is not None:
        return f" in [{lo}, {hi}]"
    if lo is not None:
        return f" >= {lo}"
    if hi is not None:
        return f" <= {hi}"
    return ""


def _check_range(value: float, meta: dict, key: str, file: str, kind: str) -> None:
    lo, hi = meta.get("lo"), meta.get("hi")
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        raise ConfigError(file, key, value, f"{kind}{_range_text(meta)}", "is out of range")
