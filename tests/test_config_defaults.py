"""Every default is written once: ``config.yaml`` (the shipped defaults, with the comments users read) and the
schema (the :func:`~gws.config.spec` fields of the sections it is checked against) agree, key for key and value
for value, all the way down.

The walk follows the schema as the loader does: each section of :class:`~gws.app.config.Config`, the dataclass
sub-sections (``features.window``, ``decisions.stability``, ``collect.set1`` ...), and the typed sections
(``arm``, ``gripper``, ``sensors``, ``camera``, ``policy.initial`` ...) by the ``type:`` that config.yaml
names. A schema default config.yaml lacks would be a second, unseen default (it applies to a user's file that
leaves the key out only where a typed section changes type); a config.yaml value the schema's default does not
share makes code that builds the dataclass itself (tests, benchmarks, the sections a typed section drops) run
on another setting than the shipped one.
"""

from __future__ import annotations

import dataclasses
import typing
from typing import Any

import pytest

from gws.app.config import (
    DEFAULT_CONFIG,
    DEVICE_TYPES,
    POLICY_TYPES,
    Config,
    OptoForceConfig,
    RobotiqDriverOptions,
    SimOptoForceConfig,
    SimRobotiqConfig,
    load_config,
)
from gws.config import build_dataclass, read_yaml

TYPED_TABLES: dict[str, dict[str, dict[str, type]]] = {"": DEVICE_TYPES, "policy": POLICY_TYPES}
"""Where a section typed ``Any`` in the schema finds its dataclass: by its parent section, then its own name."""

NOT_IN_THE_FILE = {"source"}
"""Config fields that are no key of config.yaml (``source``: the files a config was loaded from)."""


def _default(f: dataclasses.Field) -> Any:
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return dataclasses.MISSING


def _as_yaml(value: Any) -> Any:
    """A default as config.yaml would write it (a sub-section's dataclass as a mapping)."""
    return dataclasses.asdict(value) if dataclasses.is_dataclass(value) else value


def _same(value: Any, default: Any) -> bool:
    """YAML's value equals the schema's default, bools as bools (``1 == True`` is no agreement)."""
    if isinstance(default, list | tuple):
        return (isinstance(value, list | tuple) and len(value) == len(default)
                and all(_same(v, d) for v, d in zip(value, default, strict=True)))
    return value == default and isinstance(value, bool) == isinstance(default, bool)


def disagreements(cls: type, raw: dict[str, Any], prefix: str, defaults: Any = None) -> list[str]:
    """What config.yaml's mapping ``raw`` (the section ``prefix``) and the dataclass ``cls`` disagree on.
    ``defaults``: the instance whose values are this sub-section's defaults (a sub-section field's default),
    else each field's own default."""
    problems: list[str] = []
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if not (cls is Config and f.name in NOT_IN_THE_FILE)}
    problems += [f"{prefix}{key}: in config.yaml, not in the schema ({cls.__name__})" for key in raw
                 if key not in fields]
    for name, f in fields.items():
        key = f"{prefix}{name}"
        if name not in raw:
            if _default(f) is not dataclasses.MISSING or hints[name] is Any:
                problems.append(f"{key}: the schema's default {_as_yaml(_default(f))!r} is not in config.yaml")
            continue
        value = raw[name]
        if hints[name] is Any:  # a typed section: the dataclass of the type config.yaml names
            section = {"type": value} if isinstance(value, str) else value
            kinds = TYPED_TABLES[prefix.rstrip(".")][name]
            problems += disagreements(kinds[section["type"]], section, f"{key}.")
            continue
        default = getattr(defaults, name) if defaults is not None else _default(f)
        if dataclasses.is_dataclass(hints[name]):
            own = None if default is dataclasses.MISSING else default
            problems += disagreements(typing.cast(type, hints[name]), value, f"{key}.", own)
        elif default is not dataclasses.MISSING and not _same(value, default):
            problems.append(f"{key}: config.yaml has {value!r}, the schema's default is {default!r}")
    return problems


def test_config_yaml_and_the_schema_defaults_agree() -> None:
    problems = disagreements(Config, read_yaml(DEFAULT_CONFIG), "")
    assert not problems, "config.yaml and the schema disagree:\n" + "\n".join(problems)


def _sections(cls: type, raw: dict[str, Any], prefix: str) -> list[tuple[type, dict[str, Any], str]]:
    """Every (dataclass, config.yaml mapping, prefix) of the walk, typed sections by their config.yaml type."""
    out = [(cls, raw, prefix)]
    hints = typing.get_type_hints(cls)
    for name, value in raw.items():
        if hints.get(name) is Any:
            section = {"type": value} if isinstance(value, str) else value
            out += _sections(TYPED_TABLES[prefix.rstrip(".")][name][section["type"]], section, f"{prefix}{name}.")
        elif isinstance(value, dict) and dataclasses.is_dataclass(hints.get(name)):
            out += _sections(typing.cast(type, hints[name]), value, f"{prefix}{name}.")
    return out


@pytest.mark.parametrize(("cls", "raw", "prefix"), [
    pytest.param(c, r, p, id=p.rstrip(".") or "Config")
    for c, r, p in _sections(Config, read_yaml(DEFAULT_CONFIG), "") if c is not Config])
def test_every_schema_default_is_within_its_declared_range(cls: type, raw: dict[str, Any], prefix: str) -> None:
    """The defaults themselves, written as a YAML section, pass the loader's checks (ranges, choices, lengths,
    the sections' own rules); the keys without a default take config.yaml's value."""
    hints = typing.get_type_hints(cls)
    section = {}
    for f in dataclasses.fields(cls):
        default = _default(f)
        if hints[f.name] is Any or (default is dataclasses.MISSING and f.name not in raw):
            continue
        section[f.name] = raw[f.name] if default is dataclasses.MISSING else _as_yaml(default)
    build_dataclass(cls, section, prefix.rstrip("."), "the schema's defaults")


def test_the_shipped_defaults_load() -> None:
    """config.yaml alone passes the loader (so its values are within the ranges the schema declares)."""
    assert load_config().scan.n_scans >= 1


def test_the_emulated_types_take_the_real_drivers_keys() -> None:
    """``sim_optoforce`` and ``sim_robotiq`` share the real drivers' keys by :func:`~gws.config.spec_of`: the
    same ranges, and the same defaults but where the emulation needs its own (the emulated sensors' 400
    counts/N; the in-process links' shorter waits)."""
    def limits(f: dataclasses.Field) -> dict[str, Any]:
        return {k: v for k, v in f.metadata.items() if k != "doc"}

    own = {SimOptoForceConfig: {"sensitivity"},
           SimRobotiqConfig: {"timeout_s", "activation_timeout_s", "mode_change_timeout_s", "ack_timeout_s"}}
    for sim, real in ((SimOptoForceConfig, OptoForceConfig), (SimRobotiqConfig, RobotiqDriverOptions)):
        shared = {f.name: f for f in dataclasses.fields(real) if f.metadata}
        for f in dataclasses.fields(sim):
            if f.name in shared:
                assert limits(f) == limits(shared[f.name]), f"{sim.__name__}.{f.name}"
                assert (_default(f) == _default(shared[f.name])) != (f.name in own[sim]), f"{sim.__name__}.{f.name}"
