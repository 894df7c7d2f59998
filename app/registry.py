"""The types a ``type:`` can name: per device section and per decision of the ``policy:`` section, each
type's options dataclass and where it came from; and the plugins that add to them.

The shipped types are registered by :mod:`gws.app.config`, through the same :func:`register_device_type`
and :func:`register_policy_type` a lab's own code may call. A package adds its types without touching
gws by Python entry points, in the groups :data:`DEVICE_GROUP` and :data:`POLICY_GROUP`, each named
``SECTION.TYPE`` and pointing at the options dataclass (docs/api.md#plugins)::

    [project.entry-points."gws.policies"]
    "regrasp.nudge" = "gws_nudge:NudgeOptions"

The entry points are loaded once per process, when a configuration is first loaded (:func:`load_plugins`);
a type that came from one is then chosen and checked like a shipped one. A plugin that cannot be
imported, or that names a type that exists, costs one warning line naming the entry point and its
package, and nothing else: the other types keep working.
"""

from __future__ import annotations

import dataclasses
import logging
from importlib.metadata import EntryPoint, entry_points
from typing import Any

from gws.hal.builders import SECTIONS

log = logging.getLogger("gws.plugins")

DEVICE_GROUP = "gws.devices"
"""The entry-point group of device types: ``arm.NAME``, ``gripper.NAME``, ``sensors.NAME``, ``camera.NAME``."""
POLICY_GROUP = "gws.policies"
"""The entry-point group of decision makers: ``initial.NAME``, ``encoder.NAME``, ``stability.NAME``,
``regrasp.NAME``."""
POLICY_KINDS = ("initial", "encoder", "stability", "regrasp")
"""The decisions of the ``policy:`` section, in the order the section is checked."""
SHIPPED = "shipped"

DEVICE_TYPES: dict[str, dict[str, type]] = {section: {} for section in SECTIONS}
"""Per device section, its types and their options dataclasses."""
POLICY_TYPES: dict[str, dict[str, type]] = {kind: {} for kind in POLICY_KINDS}
"""Per decision of the ``policy:`` section, its types and their options dataclasses."""
ORIGINS: dict[tuple[str, str], str] = {}
"""Where each type came from, by (section as the config names it, type): ``shipped``, ``package NAME
VERSION`` for a plugin, ``module NAME`` for a type registered by a call."""

_problems: list[str] | None = None
"""The plugins' problems, one line each, once :func:`load_plugins` has run."""


def register_device_type(section: str, type_name: str, cls: type, *, origin: str | None = None) -> None:
    """Adds a device type (``gripper: robotiq_tcp``) with its options dataclass to the schema.

    Args:
        section: the device section, one of ``arm``, ``gripper``, ``sensors``, ``camera``.
        type_name: what the section's ``type:`` names.
        cls: the options dataclass: a ``type`` field, the type's keys as :func:`gws.config.spec` fields,
            and ``BACKEND = "module:function"`` naming the builder (``build(options, ctx)`` -> the device).
        origin: where it comes from, for ``gws-check --list-types`` (default: ``module`` and ``cls``'s module).

    Returns:
        None.

    Raises:
        ValueError: ``section`` is no device section, or the section has a type of that name already.
        TypeError: ``cls`` is not a dataclass with a ``type`` field.
    """
    _register(DEVICE_TYPES, section, section, type_name, cls, origin)


def register_policy_type(kind: str, type_name: str, cls: type, *, origin: str | None = None) -> None:
    """Adds a decision maker's type (``policy.regrasp: random``) with its options dataclass to the schema.

    Args:
        kind: the decision, one of ``initial``, ``encoder``, ``stability``, ``regrasp``.
        type_name: what ``policy.KIND``'s ``type:`` names.
        cls: the options dataclass: a ``type`` field, the type's keys as :func:`gws.config.spec` fields,
            and ``BACKEND = "module:function"`` naming the builder (``build(options, config)`` -> the decision
            maker, which implements the Protocol of :mod:`gws.skills.decisions` for that decision).
        origin: where it comes from, for ``gws-check --list-types`` (default: ``module`` and ``cls``'s module).

    Returns:
        None.

    Raises:
        ValueError: ``kind`` is no decision of the policy section, or it has a type of that name already.
        TypeError: ``cls`` is not a dataclass with a ``type`` field.
    """
    _register(POLICY_TYPES, kind, f"policy.{kind}", type_name, cls, origin)


def _register(table: dict[str, dict[str, type]], key: str, label: str, type_name: str, cls: type,
              origin: str | None) -> None:
    if key not in table:
        raise ValueError(f"{key!r} is not a section with types: expected one of {', '.join(table)}")
    if not isinstance(cls, type) or not dataclasses.is_dataclass(cls) or \
            "type" not in {f.name for f in dataclasses.fields(cls)}:
        raise TypeError(f"{label} type {type_name!r}: {cls!r} is not an options dataclass with a type field")
    if type_name in table[key]:
        raise ValueError(f"{label} type {type_name!r} exists already ({ORIGINS.get((label, type_name), SHIPPED)})")
    table[key][type_name] = cls
    ORIGINS[(label, type_name)] = origin or f"module {cls.__module__}"


def load_plugins() -> list[str]:
    """Registers the types of every installed plugin (entry points of :data:`DEVICE_GROUP` and
    :data:`POLICY_GROUP`), once per process; each problem is logged as one warning line.

    Returns:
        The problems, one line each (empty when every plugin loaded).
    """
    global _problems
    if _problems is not None:
        return _problems
    _problems = []
    for group, table, register in ((DEVICE_GROUP, DEVICE_TYPES, register_device_type),
                                   (POLICY_GROUP, POLICY_TYPES, register_policy_type)):
        for ep in sorted(entry_points(group=group), key=lambda e: (_package(e), e.name)):
            problem = _load(ep, table, register)
            if problem:
                line = f"gws: plugin {group} entry point {ep.name} = {ep.value} ({_package(ep)}): {problem}; skipped"
                _problems.append(line)
                log.warning("%s", line)
    return _problems


def _package(ep: EntryPoint) -> str:
    dist = getattr(ep, "dist", None)
    return f"package {dist.name} {dist.version}" if dist is not None else "an unknown package"


def _load(ep: EntryPoint, table: dict[str, dict[str, type]], register: Any) -> str:
    """Registers one entry point's type; returns what went wrong ("" when nothing did)."""
    key, _, type_name = ep.name.partition(".")
    if key not in table or not type_name:
        return f"its name is not SECTION.TYPE with SECTION one of {', '.join(table)}"
    try:
        cls = ep.load()
    except Exception as e:  # whatever the plugin's import raises, the shipped types go on working
        return f"cannot be imported ({type(e).__name__}: {' '.join(str(e).split())})"
    try:
        register(key, type_name, cls, origin=_package(ep))
    except (TypeError, ValueError) as e:
        return str(e)
    return ""


def type_listing() -> list[tuple[str, str, str]]:
    """Every type a ``type:`` can name, device sections first, each kind's in the order registered.

    Returns:
        (section as the config names it, type, origin) per type.
    """
    rows = [(section, name) for section, kinds in DEVICE_TYPES.items() for name in kinds]
    rows += [(f"policy.{kind}", name) for kind, kinds in POLICY_TYPES.items() for name in kinds]
    return [(label, name, ORIGINS.get((label, name), "?")) for label, name in rows]
