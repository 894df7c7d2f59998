"""gws: grasping an unknown object with fingertip force sensing alone.

Sub-packages, in layers (each imports only from those above it in this list; ``tests/test_layers.py``):
``config`` (schema machinery, shared sections), ``description`` (the 3F hand and the Fetch as numbers and
URDF text), ``hal`` (device Protocols, types, errors, limits, real backends, emulators), ``skills`` (the
grasp interaction, release and probe line as tickable state machines; the decision Protocols),
``planners`` (particle filter, scan and grasp planning, kinematics, motion planning, baselines),
``sim_backend`` / ``behaviors`` / ``models`` (pybullet simulation, py_trees leaves, torch models),
``data`` (HDF5 records, datasets, the collection plan) and ``app`` (config root, assembly, commands).

The Python API (docs/api.md) is exported here: :func:`load_config`, :func:`open_session`,
:func:`build_tree`, :func:`run_episodes`, the type registries, and ``gws.eval`` (the evaluations). Each
name is imported when first used, so ``import gws`` loads neither torch nor the simulator.
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

_EXPORTS = {
    "load_config": "gws.api", "open_session": "gws.api", "build_tree": "gws.api", "run_episodes": "gws.api",
    "RunResult": "gws.app.episodes", "EpisodeSummary": "gws.app.episodes", "Tick": "gws.app.episodes",
    "Trial": "gws.app.episodes", "ConfigError": "gws.config.schema",
    "register_device_type": "gws.app.registry", "register_policy_type": "gws.app.registry",
}
"""Each public name and the module it comes from, imported on first use (:func:`__getattr__`)."""

__all__ = ["ConfigError", "EpisodeSummary", "RunResult", "Tick", "Trial", "__version__", "build_tree", "eval",
           "load_config", "open_session", "register_device_type", "register_policy_type", "run_episodes"]


def __getattr__(name: str) -> Any:
    if name == "eval":
        return importlib.import_module("gws.eval")
    if name in _EXPORTS:
        value = getattr(importlib.import_module(_EXPORTS[name]), name)
        globals()[name] = value  # once: later uses are plain attribute reads
        return value
    raise AttributeError(f"module 'gws' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*__all__, *(name for name in globals() if name.startswith("__"))})
