"""The configuration root: every section of ``config.yaml`` composed from where it is defined, and the loader.

``config.yaml`` (shipped inside the package) holds every default. ``--config FILE`` (any number of times)
names files laid over it in order: a robot file, then an emulator overlay, then one experiment's changes;
a user writes only what changes. Every key is checked against the schema; an unknown key, a wrong type or
an out-of-range value raises :class:`~gws.config.ConfigError` with one line naming the file, the key, the
value and what is allowed.

``--set KEY=VALUE`` (any number of times; ``overrides`` of :func:`load_config`) lays single keys over all
the files, last: the value is read as YAML and checked like a file's, and its errors name ``--set``.

Sections that pick an implementation carry a ``type:``. The device sections (``arm``, ``gripper``,
``sensors``, ``camera``) and the decision makers (``policy.initial``, ``policy.encoder``,
``policy.stability``, ``policy.regrasp``) each have one options dataclass per type, defined beside the
builder that its ``BACKEND = "module:function"`` names (:mod:`gws.hal.builders` for devices,
:func:`build_policy` for policies); this module registers the shipped ones in the tables of
:mod:`gws.app.registry` (:data:`DEVICE_TYPES`, :data:`POLICY_TYPES`), where plugins add theirs.
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import functools
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from gws.app.registry import (
    DEVICE_TYPES,
    POLICY_TYPES,
    SHIPPED,
    load_plugins,
    register_device_type,
    register_policy_type,
)
from gws.config import (
    ConfigError,
    PhysicsConfig,
    SafetyConfig,
    WorkspaceConfig,
    build_dataclass,
    build_typed,
    builder_of,
    read_yaml,
    spec,
)
from gws.data.plan import CollectConfig, CollectSet
from gws.hal.builders import NoCameraConfig
from gws.hal.fetch.options import FetchRosbridgeConfig
from gws.hal.openni2.options import OpenNI2Config
from gws.hal.optoforce.options import OptoForceConfig
from gws.hal.realsense.options import RealSenseConfig
from gws.hal.robotiq.options import RobotiqDriverOptions, RobotiqRtuConfig, RobotiqTcpConfig
from gws.models.belief_options import BeliefRegraspOptions
from gws.models.settings import (
    AutoencoderConfig,
    AutoencoderEncoderOptions,
    DecisionsConfig,
    LearnedRegraspOptions,
    LearnedStabilityOptions,
)
from gws.planners.grasp_sampler import RandomInitialOptions
from gws.planners.policies import LiftTestOptions, NoEncoderOptions, RandomRegraspOptions
from gws.planners.scan import ScanSettings
from gws.planners.touch_height import TouchInitialOptions
from gws.planners.vision import VisionInitialOptions
from gws.sim_backend.options import (
    SimCameraConfig,
    SimFetchArmConfig,
    SimGripperConfig,
    SimOptoForceConfig,
    SimRobotiqConfig,
    SimSensorsConfig,
    SimWristArmConfig,
)
from gws.skills.interaction import GraspConfig

__all__ = [
    "DEFAULT_CONFIG", "DEVICE_TYPES", "POLICY_TYPES", "CollectConfig", "CollectSet", "Config", "ConfigError",
    "FetchRosbridgeConfig", "GraspConfig", "LocalizationConfig", "NoCameraConfig", "OptoForceConfig",
    "PhysicsConfig", "PolicyConfig", "RobotiqDriverOptions", "RobotiqRtuConfig", "RobotiqTcpConfig", "RunConfig",
    "SafetyConfig", "ScanSettings", "SimCameraConfig", "SimConfig", "SimFetchArmConfig", "SimGripperConfig",
    "SimOptoForceConfig", "SimRobotiqConfig", "SimSensorsConfig", "SimWristArmConfig", "WorkspaceConfig",
    "add_config_argument", "add_config_options", "build_dataclass", "build_policy", "load_config", "read_yaml",
    "register_device_type", "register_policy_type", "spec",
]

DEFAULT_CONFIG = Path(__file__).resolve().parent.parent / "config.yaml"


# --- the application's own sections --------------------------------------------------------------------------
@dataclass(frozen=True)
class SimConfig:
    gui: bool = spec(False, doc="open the pybullet GUI")
    seed: int = spec(0, lo=0, hi=2**31 - 1)
    objects: str = spec("validation.yaml", doc="object set: a path, or the name of a set shipped in "
                        "sim_backend/object_sets (the validation objects: the test objects are for the tables only)")


@dataclass(frozen=True)
class LocalizationConfig:
    """The touch-localization particle filter (docs/method.md#touch-localization)."""

    n_particles: int = spec(5000, lo=10, hi=1_000_000)
    motion_sigma: float = spec(0.005, lo=0.0, hi=0.1, doc="m, Gaussian motion model per scan")
    touched_sigma: float = spec(0.005, lo=0.0, hi=0.2, doc="m, the motion model after a scan that touched")
    push_distance: float = spec(0.0, lo=0.0, hi=0.2,
                                doc="m: after a touch, particles move U(0, this) along that scan (0 = paper)")
    free_radius: float = spec(0.025, lo=0.0, hi=0.2, doc="m around the contact-free swept path")
    contact_radius: float = spec(0.03, lo=0.0, hi=0.2, doc="m around the contact point")
    free_weight: float = spec(0.1, lo=1e-6, hi=1.0, doc="factor for particles on the free path")
    contact_weight: float = spec(30.0, lo=1.0, hi=1000.0, doc="factor for particles near the contact")
    contact_offset: float = spec(0.03, lo=0.0, hi=0.2, doc="m past the contact for the up-weighted disc (0 = paper)")
    model: str = spec("ellipse", choices=("occupancy", "disk", "ellipse"),
                      doc="measurement model: the paper's occupancy bands, object disks with a radius, or object "
                          "ellipses (semi-axes and yaw: elongated objects, the disk's other knobs apply)")
    radius_min: float = spec(0.01, lo=0.001, hi=0.2, doc="disk model: smallest object radius, m")
    radius_max: float = spec(0.07, lo=0.001, hi=0.3, doc="disk model: largest object radius, m")
    radius_sigma: float = spec(0.002, lo=0.0, hi=0.05, doc="disk model: radius jitter per scan, m")
    contact_sigma: float = spec(0.006, lo=1e-4, hi=0.1, doc="disk model: std of a touch vs the disk's, m")
    miss_weight: float = spec(0.1, lo=1e-6, hi=1.0, doc="disk model: factor of a predicted touch not felt")
    stray_weight: float = spec(0.0333, lo=1e-6, hi=1.0, doc="disk model: floor of a touch it does not explain")
    push_weight: float = spec(0.1, lo=0.0, hi=1.0,
                              doc="disk and ellipse models: odds of an unfelt push that moves a met object (0 = none)")
    aspect_min: float = spec(0.2, lo=0.05, hi=1.0, doc="ellipse model: smallest minor / major semi-axis")
    aspect_sigma: float = spec(0.03, lo=0.0, hi=0.5, doc="ellipse model: aspect jitter per scan")
    yaw_sigma: float = spec(0.05, lo=0.0, hi=1.0, doc="ellipse model: yaw jitter per scan, rad")


@dataclass(frozen=True)
class PolicyConfig:
    """Which decision makers the tree uses: one ``type:`` section each (:data:`POLICY_TYPES`), plus the
    loop's two numbers. ``policy.stability: lift_test`` is short for ``{type: lift_test}``."""

    initial: Any = None
    """``policy.initial``: the initial grasp around the location estimate."""
    encoder: Any = None
    """``policy.encoder``: the haptic features H of a grasp (``none`` for the baselines)."""
    stability: Any = None
    """``policy.stability``: Stability?, the probability that the grasp holds."""
    regrasp: Any = None
    """``policy.regrasp``: Adjust, the adjustment of the grasp."""
    p_threshold: float | None = spec(None, lo=0.0, hi=1.0, doc="Stability? succeeds above this (chosen on the "
                                     "validation objects, docs/protocol.md); null: the stability estimator's own "
                                     "threshold (a learned one's, chosen on held-out data; 0.5 for the lift test)")
    max_trials: int = spec(4, lo=1, hi=20, doc="T_max: grasps in all, the initial one included")


@dataclass(frozen=True)
class RunConfig:
    """gws-run: tick rate, stage time-outs (wall clock), records."""

    tick_hz: float = spec(100.0, lo=1.0, hi=1000.0, doc="behaviour-tree ticks per second of robot time")
    scan_timeout_s: float = spec(300.0, lo=1.0, hi=36000.0)
    grasp_timeout_s: float = spec(120.0, lo=1.0, hi=36000.0, doc="per grasp interaction stage")
    episode_timeout_s: float = spec(1200.0, lo=1.0, hi=360000.0)
    verify_s: float = spec(0.5, lo=0.0, hi=60.0, doc="extra hold before the final success label")
    record_dir: str = spec("runs", doc="run records go to RECORD_DIR/<time>/")


@dataclass(frozen=True)
class Config:
    physics: PhysicsConfig
    workspace: WorkspaceConfig
    safety: SafetyConfig
    grasp: GraspConfig
    sim: SimConfig
    localization: LocalizationConfig
    scan: ScanSettings
    policy: PolicyConfig
    run: RunConfig
    collect: CollectConfig
    features: AutoencoderConfig
    decisions: DecisionsConfig
    arm: Any
    gripper: Any
    sensors: Any
    camera: Any
    source: str = ""

    def with_overrides(self, **sections: Any) -> Config:
        """A copy with whole sections or ``section={key: value}`` changes replaced (validated types kept)."""
        changes = {}
        for name, value in sections.items():
            current = getattr(self, name)
            changes[name] = dataclasses.replace(current, **value) if isinstance(value, dict) else value
        return dataclasses.replace(self, **changes)


SHIPPED_DEVICE_TYPES: dict[str, dict[str, type]] = {
    "arm": {"sim_wrist": SimWristArmConfig, "sim_fetch": SimFetchArmConfig, "fetch_rosbridge": FetchRosbridgeConfig},
    "gripper": {"sim": SimGripperConfig, "robotiq_tcp": RobotiqTcpConfig, "robotiq_rtu": RobotiqRtuConfig,
                "sim_robotiq": SimRobotiqConfig},
    "sensors": {"sim": SimSensorsConfig, "optoforce": OptoForceConfig, "sim_optoforce": SimOptoForceConfig},
    "camera": {"sim": SimCameraConfig, "none": NoCameraConfig, "realsense": RealSenseConfig, "openni2": OpenNI2Config},
}
"""Per device section, the shipped types and their options dataclasses."""

SHIPPED_POLICY_TYPES: dict[str, dict[str, type]] = {
    "initial": {"random": RandomInitialOptions, "vision": VisionInitialOptions, "touch": TouchInitialOptions},
    "encoder": {"none": NoEncoderOptions, "autoencoder": AutoencoderEncoderOptions},
    "stability": {"lift_test": LiftTestOptions, "learned": LearnedStabilityOptions},
    "regrasp": {"random": RandomRegraspOptions, "learned": LearnedRegraspOptions, "belief": BeliefRegraspOptions},
}
"""Per decision of the ``policy:`` section, the shipped types and their options dataclasses."""


def _register_shipped() -> None:
    """The shipped types go into the registry the way a plugin's do."""
    for section, types in SHIPPED_DEVICE_TYPES.items():
        for name, cls in types.items():
            register_device_type(section, name, cls, origin=SHIPPED)
    for kind, types in SHIPPED_POLICY_TYPES.items():
        for name, cls in types.items():
            register_policy_type(kind, name, cls, origin=SHIPPED)


_register_shipped()


def build_policy(options: Any, config: Config) -> Any:
    """The decision maker a ``policy.*`` section names, from its builder (``BACKEND``)."""
    return builder_of(options)(options, config)


_SECTIONS = {f.name: f for f in dataclasses.fields(Config) if f.name != "source"}
_SECTION_TYPES = {"physics": PhysicsConfig, "workspace": WorkspaceConfig, "safety": SafetyConfig,
                  "grasp": GraspConfig, "sim": SimConfig, "localization": LocalizationConfig, "scan": ScanSettings,
                  "run": RunConfig, "collect": CollectConfig, "features": AutoencoderConfig,
                  "decisions": DecisionsConfig}


# --- loading -------------------------------------------------------------------------------------------------
def non_negative_int(text: str) -> int:
    """argparse type of seeds and indices: an integer >= 0, else argparse's one-line error naming the option
    (``argument --seed: -3 is negative: expected an integer >= 0``)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer: expected an integer >= 0") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"{value} is negative: expected an integer >= 0")
    return value


def add_config_argument(parser: Any) -> None:
    """The ``--config FILE`` option every command shares: files laid over the defaults, in order."""
    parser.add_argument("--config", type=Path, action="append", metavar="FILE",
                        help="a YAML file laid over the default config.yaml; give it again to lay several in order "
                             "(e.g. a robot file, an emulator overlay, then one experiment's changes)")


def add_config_options(parser: Any) -> None:
    """The configuration options every command that reads it shares: ``--config FILE`` (files laid over the
    defaults, in order) and ``--set KEY=VALUE`` (single keys laid over the files, last), for
    ``load_config(args.config, overrides=args.set)``."""
    add_config_argument(parser)
    parser.add_argument("--set", action="append", metavar="KEY=VALUE",
                        help="one config key laid over every --config file, e.g. --set scan.n_scans=5 or "
                             "--set policy.regrasp=random: a dotted key, its value read as YAML and checked like a "
                             "file's; repeatable, applied in order")


OVERRIDE_SOURCE = "--set"
"""Where the errors of a ``KEY=VALUE`` override say the value came from."""
MAPPING_SOURCE = "overrides"
"""Where the errors of an override given as a mapping (the Python API's) say the value came from."""
OVERRIDE_FORM = "KEY=VALUE with a dotted key, e.g. scan.n_scans=5"
"""What a malformed override is told to be."""


def load_config(paths: str | Path | Sequence[str | Path] | None = None,
                overrides: Mapping[str, Any] | Sequence[str] | None = None) -> Config:
    """The default configuration with the files ``paths`` (one, several, or none) laid over it in order,
    then ``overrides`` (``["KEY=VALUE", ...]``, each value YAML, as ``--set`` gives them; or a mapping of
    dotted keys to values) over them all, one after the other, validated. Each value's errors name the file
    it came from (``--set`` or ``overrides`` for an override). The plugins' types are registered first
    (:func:`gws.app.registry.load_plugins`)."""
    load_plugins()
    files = [] if paths is None else [paths] if isinstance(paths, str | Path) else list(paths)
    raw = read_yaml(DEFAULT_CONFIG)
    sources: dict[str, str] = {}
    _mark(raw, "", str(DEFAULT_CONFIG), sources)
    for path in files:
        _overlay(raw, read_yaml(path), "", str(path), sources)
    layers = [str(p) for p in files]
    for key, value, src, text in parse_overrides(overrides):
        for part in reversed(key.split(".")):
            value = {part: value}
        _overlay(raw, value, "", src, sources)
        layers.append(f"{src} {text}")
    cfg = _build_config(raw, sources)
    return dataclasses.replace(cfg, source=" + ".join(layers) if layers else str(DEFAULT_CONFIG))


def parse_overrides(overrides: Mapping[str, Any] | Sequence[str] | None) -> list[tuple[str, Any, str, str]]:
    """``(dotted key, value, source, KEY=VALUE text)`` per override, in order; a ``KEY=VALUE`` string has its
    value read as YAML, a mapping's values are taken as they are. A malformed one raises
    :class:`ConfigError` naming its source."""
    out: list[tuple[str, Any, str, str]] = []
    if overrides is None:
        return out
    if isinstance(overrides, Mapping):
        for key, value in overrides.items():
            text = f"{key}={json.dumps(value, default=str)}"
            out.append((_dotted(key, MAPPING_SOURCE, text), copy.deepcopy(value), MAPPING_SOURCE, text))
        return out
    for item in [overrides] if isinstance(overrides, str) else overrides:
        text = str(item)
        key, sep, value_text = text.partition("=")
        if not sep:
            raise ConfigError(OVERRIDE_SOURCE, "", text, OVERRIDE_FORM, "is not KEY=VALUE")
        key = _dotted(key.strip(), OVERRIDE_SOURCE, text)
        try:
            value = yaml.safe_load(value_text)
        except yaml.YAMLError:
            raise ConfigError(OVERRIDE_SOURCE, key, value_text.strip(),
                              "a YAML value, e.g. 5, true, [0.7, 0.0] or {type: random}", "is not valid YAML") from None
        out.append((key, value, OVERRIDE_SOURCE, text))
    return out


def _dotted(key: Any, src: str, text: str) -> str:
    if not isinstance(key, str) or not all(part and part.strip() == part for part in key.split(".")):
        raise ConfigError(src, "", text, OVERRIDE_FORM, "does not name a key")
    return key


def _mark(tree: Any, prefix: str, src: str, sources: dict[str, str]) -> None:
    if isinstance(tree, dict):
        for k, v in tree.items():
            key = f"{prefix}{k}"
            sources[key] = src
            _mark(v, key + ".", src, sources)


def _type_of(section: Any) -> Any:
    return section if isinstance(section, str) else section.get("type") if isinstance(section, dict) else None


def _overlay(base: dict, top: dict, prefix: str, src: str, sources: dict[str, str]) -> None:
    """Lays ``top`` over ``base``; a typed section (``type:``) naming another type replaces the whole section,
    so the old type's keys do not leak into the new one."""
    for k, v in top.items():
        key = f"{prefix}{k}"
        old = base.get(k)
        new_type = _type_of(v)
        replace_section = (isinstance(old, dict | str) and isinstance(v, dict | str) and new_type is not None
                           and (isinstance(v, str) or "type" in v) and new_type != _type_of(old))
        if isinstance(v, dict) and isinstance(old, dict) and not replace_section:
            sources[key] = src
            _overlay(old, v, key + ".", src, sources)
        else:
            base[k] = v
            sources[key] = src
            _mark(v, key + ".", src, sources)


def _build_config(raw: dict[str, Any], sources: dict[str, str]) -> Config:
    default_src = str(DEFAULT_CONFIG)

    def src(key: str) -> str:
        return sources.get(key, default_src)

    for name in raw:
        if name not in _SECTIONS:
            raise ConfigError(src(name), name, raw[name], f"one of the sections {', '.join(_SECTIONS)}",
                              "is an unknown section")
    built: dict[str, Any] = {}
    for name in _SECTIONS:
        section = raw.get(name, {})
        if not isinstance(section, dict):
            raise ConfigError(src(name), name, section, "a mapping of keys to values", "is not a mapping")
        if name in DEVICE_TYPES:
            built[name] = build_typed(DEVICE_TYPES[name], section, name, src, what="device type")
        elif name == "policy":
            built[name] = _build_policy_section(section, src)
        else:
            built[name] = build_dataclass(_SECTION_TYPES[name], section, name, src)
    for sec, lo_key, hi_key in ORDERED_PAIRS:
        lo, hi = getattr(built[sec], lo_key), getattr(built[sec], hi_key)
        if lo > hi:
            key = f"{sec}.{lo_key}"
            raise ConfigError(src(key), key, lo, f"{key} <= {sec}.{hi_key} (= {hi!r}, from {src(f'{sec}.{hi_key}')})",
                              f"is above {sec}.{hi_key}")
    return Config(**built)


ORDERED_PAIRS = (
    ("localization", "radius_min", "radius_max"),
    ("safety", "min_palm_height", "max_palm_height"),
)
"""Cross-field rules the schema of one key cannot check: (section, lower key, upper key), lower <= upper."""


def _short_form_source(src: Any, section: str, key: str) -> str:
    """Where a key of a section written as its type name came from: the type, from the file of the name."""
    return src(section) if key == f"{section}.type" else src(key)


def _build_policy_section(section: dict[str, Any], src: Any) -> PolicyConfig:
    rest = dict(section)
    typed = {}
    for name, kinds in POLICY_TYPES.items():
        key = f"policy.{name}"
        sub = rest.pop(name, None)
        if sub is None:
            raise ConfigError(src(key), key, None, f"a section with a type: ({', '.join(sorted(kinds))})", "is missing")
        where = src
        if isinstance(sub, str):  # the short form: its type, from the file that wrote it
            sub = {"type": sub}
            where = functools.partial(_short_form_source, src, key)
        if not isinstance(sub, dict):
            raise ConfigError(src(key), key, sub, f"a type name or a section with a type: ({', '.join(sorted(kinds))})",
                              "has the wrong type")
        typed[name] = build_typed(kinds, sub, key, where, what="policy type")
    return dataclasses.replace(build_dataclass(PolicyConfig, rest, "policy", src), **typed)
