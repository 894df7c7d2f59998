"""``gws-collect``: the visio-haptic grasping dataset, collected with the paper's protocol in simulation or
on the devices.

``gws-collect --out DIR`` collects the protocol of the config's ``collect`` section (about 7,800 grasp
interactions on the defaults) into DIR as HDF5 shards, with all cores, a progress bar and a summary at
the end. Re-running the same command continues where a killed run stopped; ``--repair`` re-collects a
damaged shard instead of stopping at it; ``--ray ADDRESS`` runs the shards on a Ray cluster (docs/cluster.md):
the shards travel back and this process alone writes DIR, unless ``--ray-shared`` says every node sees DIR.
``--protocol NAME`` starts from a shipped protocol (``data/protocols/NAME.yaml``, laid over the defaults
and under every ``--config``): ``test`` collects the stability test set (about 29 interactions of each of
the 20 test objects).

On a config whose devices are all real (``gws-collect --config config.robot.yaml --out DIR [--objects FILE]``)
the same plan is collected on the robot, in this process, with the operator at the terminal
(:mod:`gws.app.real_collection`, docs/devices.md#collecting-on-your-robot); ``--emulated`` rehearses that on
the real drivers against the device emulators with the simulator as the world and a scripted operator
(:mod:`gws.app.emulated_collection`). The simulator is imported on the simulated paths only.

Exit codes: 0 done, 1 collection failed (a damaged shard, a worker died, another plan in DIR),
2 bad configuration or arguments (also: no Ray head at the --ray address, no Ray token), 130 interrupted
(the finished shards are kept); on the devices, 1 also after a safe stop (the episodes collected are kept).
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TaskID,
    TaskProgressColumn,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

import gws.data
from gws.app.config import ConfigError, add_config_options, load_config, non_negative_int
from gws.app.console import make_console
from gws.app.runner import RunnerError
from gws.data.plan import CollectError, OutFolderError
from gws.data.records import RecordError

PROTOCOLS = Path(gws.data.__file__).resolve().parent / "protocols"
"""The shipped collection protocols: ``NAME.yaml``, overlays of the ``collect:`` section."""


def protocols() -> list[str]:
    """The names ``--protocol`` takes."""
    return sorted(p.stem for p in PROTOCOLS.glob("*.yaml"))


def protocol_path(name: str) -> Path:
    """The overlay file of a shipped protocol; ValueError naming the shipped ones for another name."""
    if name not in protocols():
        raise ValueError(f"--protocol {name}: expected one of {', '.join(protocols())} (the files of {PROTOCOLS})")
    return PROTOCOLS / f"{name}.yaml"


def config_files(args: argparse.Namespace) -> list[Path]:
    """The files laid over the defaults, in order: the protocol's, then every ``--config``."""
    return ([protocol_path(args.protocol)] if args.protocol else []) + list(args.config or [])


@dataclass
class _State:
    t0: float
    task: TaskID | None = None
    done: int = 0
    last: float = 0.0


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog="gws-collect", description=__doc__.split("\n\n")[0].replace("``", ""))
    ap.add_argument("--out", required=True, help="dataset folder (created; an existing one is resumed)")
    add_config_options(ap)
    ap.add_argument("--protocol", metavar="NAME",
                    help=f"a shipped protocol laid under the --config files: {', '.join(protocols())} "
                         "(test: about 29 grasps of each of the 20 test objects)")
    ap.add_argument("--seed", type=non_negative_int, help="the dataset's seed (default: sim.seed of the config)")
    ap.add_argument("--workers", type=int, help="worker processes (default: collect.workers, 0 = one per core)")
    ap.add_argument("--ray", metavar="ADDRESS", help="run the shards on a Ray cluster ('auto' or host:port)")
    ap.add_argument("--ray-shared", action="store_true",
                    help="with --ray: every node sees --out at the same path (a shared file system), so the workers "
                         "write their shards there instead of sending them back")
    ap.add_argument("--repair", action="store_true", help="move damaged shards to DIR/damaged/ and collect them again")
    ap.add_argument("--plain", action="store_true", help="no progress bar (also when stdout is not a terminal)")
    ap.add_argument("--objects", metavar="FILE",
                    help="the objects to collect, for both sets: a YAML file (objects: [{name:, material:}, ...]) or "
                         "a shipped set's name (default: the sets collect.set1/set2.objects name)")
    ap.add_argument("--emulated", action="store_true",
                    help="rehearse the collection on the devices: the real drivers against the device emulators "
                         "(--config config.emulated.yaml), the simulator as the world, a scripted operator")
    args = ap.parse_args(argv)
    if args.workers is not None and args.workers < 1:
        ap.error(f"--workers {args.workers}: expected at least 1")
    if args.ray_shared and args.ray is None:
        ap.error("--ray-shared: only with --ray ADDRESS")
    if args.protocol is not None:
        try:
            protocol_path(args.protocol)
        except ValueError as e:
            ap.error(str(e))
    return args


def main(argv: list[str] | None = None) -> int:
    from gws.app.data_cli import print_summary

    args = parse_args(argv)
    console, err = make_console(), make_console(stderr=True)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    try:
        cfg = load_config(config_files(args), overrides=args.set)
    except ConfigError as e:
        err.print(f"gws-collect: {e}", markup=False, highlight=False)
        return 2
    seed = cfg.sim.seed if args.seed is None else args.seed
    if args.emulated or on_devices(cfg):
        return main_devices(args, cfg, seed, console, err)
    from gws.app.collection import collect

    if args.objects is not None:
        from gws.app.real_collection import with_objects

        try:
            cfg = with_objects(cfg, args.objects)
        except CollectError as e:
            err.print(f"gws-collect: {e}", markup=False, highlight=False)
            return 2
    live = console.is_terminal and not args.plain
    progress = Progress(TextColumn("[bold]collecting"), BarColumn(), MofNCompleteColumn(), TaskProgressColumn(),
                        TextColumn("{task.fields[rate]}"), TimeElapsedColumn(), TextColumn("ETA"),
                        TimeRemainingColumn(), console=console, disable=not live)
    state = _State(time.perf_counter())

    def on_start(todo: int, total: int, workers: int | None) -> None:
        on = "Ray workers" if workers is None else f"{workers} {'worker' if workers == 1 else 'workers'}"
        console.print(f"gws-collect: {args.out}: {total} interactions in the plan, {total - todo} already "
                      f"collected, {todo} to go on {on} (seed {seed})", highlight=False)
        state.task = progress.add_task("collect", total=todo, rate="")

    def on_progress(n: int) -> None:
        state.done += n
        dt = time.perf_counter() - state.t0
        rate = f"{state.done / dt:.1f} interactions/s" if dt > 0 else ""
        if state.task is not None:
            progress.update(state.task, advance=n, rate=rate)
        if not live and time.perf_counter() - state.last > 30:
            state.last = time.perf_counter()
            console.print(f"  {state.done} interactions, {rate}", highlight=False)

    try:
        with progress:
            result = collect(cfg, args.out, seed, workers=args.workers, repair=args.repair, ray_address=args.ray,
                             ray_shared=args.ray_shared, on_start=on_start, on_progress=on_progress)
    except KeyboardInterrupt:
        err.print("gws-collect: interrupted; the finished shards are kept: re-run the same command to continue",
                  highlight=False)
        return 130
    except OutFolderError as e:
        err.print(f"gws-collect: {e}", markup=False, highlight=False, soft_wrap=True)
        return 2
    except (CollectError, RecordError) as e:
        err.print(f"gws-collect: {e}", markup=False, highlight=False)
        return 1
    except (ConfigError, RunnerError) as e:
        err.print(f"gws-collect: {e}", markup=False, highlight=False)
        return 2
    for name in result.repaired:
        console.print(f"re-collected damaged shard {name} (the old file is in {result.out / 'damaged'})")
    rate = result.interactions / result.wall_s if result.wall_s > 0 else float("nan")
    console.print(f"gws-collect: {result.collected} of {result.shards} shards collected now, "
                  f"{result.interactions} interactions in {result.wall_s:.0f} s ({rate:.1f}/s)", highlight=False)
    return print_summary(console, result.out)


def on_devices(cfg: Any) -> bool:
    """Whether every device the config names is a real one (no ``sim`` / ``sim_*`` type)."""
    from gws.hal.builders import SECTIONS, is_simulated

    return not any(is_simulated(getattr(cfg, k).type) for k in SECTIONS)


def main_devices(args: argparse.Namespace, cfg: Any, seed: int, console: Any, err: Any) -> int:
    """The collection on the devices (or, ``--emulated``, its rehearsal): one line per episode, the summary."""
    from gws.app.data_cli import print_summary
    from gws.app.operator import TerminalOperator
    from gws.app.real_collection import RealCollector, opened, with_objects
    from gws.app.wiring import open_session
    from gws.hal.errors import HalError

    def say(line: str) -> None:
        console.print(line, markup=False, highlight=False, soft_wrap=True)

    def fail(message: str, code: int) -> int:
        err.print(f"gws-collect: {message}", markup=False, highlight=False, soft_wrap=True)
        return code

    for flag, value in (("--ray", args.ray), ("--workers", args.workers), ("--repair", args.repair or None)):
        if value is not None:
            return fail(f"{flag}: not on the devices (one robot collects, in this process)", 2)
    world = None
    try:
        cfg = with_objects(cfg, args.objects)
        if args.emulated:
            from gws.app.emulated_collection import EmulatedWorld

            world = EmulatedWorld(cfg, seed, args.objects)
            session, operator, on_event = world.session, world.operator(), world.on_event
        else:
            session = open_session(cfg, sim=False, seed=seed)
            operator, on_event = TerminalOperator(say=say), None
        collector = RealCollector(cfg, session, operator, args.out, seed, say=say, on_event=on_event)
    except (ConfigError, CollectError, RecordError) as e:
        if world is not None:
            world.session.close()
        return fail(str(e), 2)
    except (HalError, ValueError, OSError) as e:
        return fail(str(e), 2)
    try:
        with opened(session), (operator if isinstance(operator, TerminalOperator) else contextlib.nullcontext()):
            result = collector.run()
    except OutFolderError as e:
        return fail(str(e), 2)
    except (CollectError, RecordError) as e:
        return fail(str(e), 1)
    except HalError as e:
        return fail(f"{e} (the devices were stopped; every episode collected is kept: re-run the same command "
                    "to continue)", 1)
    except KeyboardInterrupt:
        return fail("interrupted; the episodes collected are kept: re-run the same command to continue", 130)
    per = (f", {np.mean(result.robot_per_interaction_s):.1f} s per grasp on the robot's clock "
           f"({np.mean(result.per_interaction_s):.1f} s of wall time)" if result.per_interaction_s else "")
    say(f"gws-collect: {result.episodes} episodes, {result.interactions} interactions in {result.wall_s:.0f} s{per}"
        + (f", {result.paused} pauses" if result.paused else ""))
    if world is not None and world.truth:
        agree = sum(a == b for a, b in zip(result.labels, world.truth, strict=False))
        say(f"gws-collect --emulated: the lift test's labels agree with the simulator's truth on {agree} of "
            f"{len(world.truth)} grasps")
    if result.fault:
        return fail(f"safe stop: {result.fault}; the episodes collected are kept: re-run the same command to "
                    "continue", result.exit_code or 1)
    if result.stopped:
        say(f"gws-collect: stopped ({result.stopped}); re-run the same command to continue")
        return 0
    return print_summary(console, result.out)


if __name__ == "__main__":
    sys.exit(main())
