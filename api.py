"""gws as a library: load a configuration, assemble the robot, build the tree, run episodes.

Each function does what a command does, without the command's terminal: no live view, no signal
handlers, no files written, nothing printed. ``gws`` exports these names lazily (``gws.load_config``
imports this module, and the simulator and torch with it, only when first used); docs/api.md documents
them, with examples/ beside it.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from gws.app import config as _config
from gws.app import wiring as _wiring
from gws.app.config import Config
from gws.app.episodes import EpisodeSummary, RunResult, Tick, Trial, run_session
from gws.app.tree import create_root
from gws.data.records import EpisodeEntry

log = logging.getLogger("gws.api")


def load_config(path: str | Path | Sequence[str | Path] | None = None,
                overrides: Mapping[str, Any] | Sequence[str] | None = None) -> Config:
    """Loads the configuration: the shipped defaults, the files laid over them, then single keys over all.

    Args:
        path: a YAML file laid over the defaults, or several laid in order (as ``--config`` given again);
            None: the defaults alone.
        overrides: keys laid over the files, last, one after the other (as ``--set``): ``KEY=VALUE``
            strings, each value read as YAML (``["scan.n_scans=5", "policy.regrasp=random"]``), or a mapping
            of dotted keys to values (``{"scan.n_scans": 5}``).

    Returns:
        The validated configuration (:class:`gws.app.config.Config`: one frozen dataclass per section;
        ``cfg.with_overrides(section={...})`` makes a changed copy).

    Raises:
        ConfigError: a file is missing or not YAML, or a key is unknown, a value has the wrong type or is out
            of range; the message names the file (``--set`` or ``overrides`` for an override), the key, the
            value and what is allowed.
    """
    return _config.load_config(path, overrides)


def open_session(cfg: Config, *, sim: bool = True, gui: bool = False, seed: int | None = None,
                 objects: str | None = None) -> _wiring.Session:
    """Assembles the robot the configuration names, each device by the builder of its ``type:``.

    Args:
        cfg: the configuration (:func:`load_config`).
        sim: the simulated robot (pybullet), as ``gws-run --sim``; False: the real devices of the
            configuration, on the wall clock.
        gui: with ``sim``, open the pybullet GUI.
        seed: the robot's seed (default ``sim.seed``).
        objects: with ``sim``, the object set: a shipped name (``validation``, ``test``, ...) or a file
            (default ``sim.objects``).

    Returns:
        The session (:class:`gws.app.wiring.Session`), created but not started: ``session.robot`` is the
        :class:`~gws.hal.robot.Robot`; ``session.start()`` connects and activates it; ``session.close()``
        makes the safe stop and closes what the builders started. Without ``sim`` it has no scenes.

    Raises:
        ConfigError: the object set is not valid.
        ValueError: without ``sim``, the configuration names simulated devices; or a builder refused its
            options.
        HalError: a device could not be created.
    """
    return _wiring.open_session(cfg, sim=sim, gui=gui, seed=cfg.sim.seed if seed is None else seed,
                                objects=objects)


def build_tree(cfg: Config) -> Any:
    """Builds the episode's behaviour tree from the configuration, with no robot (to look at or render it).

    Args:
        cfg: the configuration (:func:`load_config`); its ``policy:`` section names the decision makers,
            which are loaded now (a learned one's checkpoint too).

    Returns:
        The root behaviour (py_trees): ``root.iterate()`` walks the nodes; ``gws-run --render-tree`` draws it.

    Raises:
        ConfigError: a decision maker's options do not fit it.
        ValueError: a checkpoint cannot be loaded or does not fit the encoder, or the safety band is below
            the grasp floor.
    """
    return create_root(_wiring.tree_parts(cfg))


def run_episodes(cfg: Config, episodes: int = 1, seed: int | None = None, *, sim: bool = True,
                 objects: str | None = None, gui: bool = False, on_tick: Callable[[Tick], None] | None = None,
                 on_trial: Callable[[Trial], None] | None = None,
                 on_episode: Callable[[EpisodeSummary, EpisodeEntry], None] | None = None) -> RunResult:
    """Runs episodes as ``gws-run`` does, with the same results for the same configuration and seed, and
    closes the robot at the end; stops after an episode that ends in a safe stop.

    Args:
        cfg: the configuration (:func:`load_config`).
        episodes: how many; episode i meets object i of the set (modulo its size) at a random pose.
        seed: the seed of object placement and the policies (default ``sim.seed``); episode i has its own
            stream, so it is the same whatever ran before it.
        sim: the simulated robot; False: the real devices of the configuration.
        objects: with ``sim``, the object set (default ``sim.objects``).
        gui: with ``sim``, open the pybullet GUI.
        on_tick: called after every tick of the tree with a :class:`Tick`.
        on_trial: called once per grasp, when it is over, with a :class:`Trial`.
        on_episode: called after every episode with its :class:`EpisodeSummary` and run record
            (:class:`gws.data.records.EpisodeEntry`).

    Returns:
        The :class:`RunResult`: each episode's summary and record, and the exit code and reason gws-run
        would give (a safe stop or a device error end the run, they do not raise).

    Raises:
        ConfigError: as :func:`open_session` and :func:`build_tree`.
        ValueError: as :func:`open_session` and :func:`build_tree`; or ``episodes`` is below 1.
        HalError: a device could not be created.
    """
    if episodes < 1:
        raise ValueError(f"episodes = {episodes}: expected at least 1")
    seed = cfg.sim.seed if seed is None else seed
    session = open_session(cfg, sim=sim, gui=gui, seed=seed, objects=objects)
    result = RunResult()
    try:
        run_session(session, cfg, episodes, seed, result=result, quiet=True, on_tick=on_tick, on_trial=on_trial,
                    on_episode=on_episode)
    finally:
        problems = session.close()
        if problems:
            log.error("safe stop problems: %s", "; ".join(problems))
    return result
