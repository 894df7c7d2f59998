"""``gws-sim``: tools on the simulated robot.

``gws-sim grasps --objects SET -n N`` runs N random grasps per object of an object set (the paper's
random policy around the object's true centre: random yaw and mode, offsets within +-2.5 cm) and prints
per-object and set-level success. ``--flips K`` re-runs K of each object's grasps from the same settled
scene with 1 mm / 1 degree of jitter and reports how often the outcome flips (repeatability).
``gws-sim localize`` runs touch localization alone and reports its error per episode.

Both run their units (an object's grasps; an episode) on the runner (:mod:`gws.app.runner`): ``--jobs N``
local processes, or ``--ray ADDRESS`` for a Ray cluster; each unit on a fresh simulated robot seeded from
the seed and the unit, so the results are the same whatever the number of workers.
"""

from __future__ import annotations

import argparse
import shlex
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)
from rich.table import Table

from gws.app.config import Config, ConfigError, add_config_options, load_config, non_negative_int
from gws.app.console import make_console
from gws.app.runner import Runner, RunnerError, run_units
from gws.config.atomic import write_json

JITTER_XYZ = 0.001
JITTER_YAW = np.radians(1.0)
MAX_DRAWS = 50


@dataclass
class ObjectResult:
    name: str
    group: str
    material: str
    grasps: int
    successes: int
    flip_trials: int = 0
    flips: int = 0
    sim_time_s: float = 0.0
    wall_time_s: float = 0.0
    outcomes: list[bool] = field(default_factory=list)

    @property
    def success_rate(self) -> float:
        return self.successes / self.grasps if self.grasps else float("nan")

    @property
    def flip_rate(self) -> float:
        return self.flips / self.flip_trials if self.flip_trials else float("nan")


class GraspBench:
    """A simulated robot that runs random grasps on one object after another (one world, reused)."""

    def __init__(self, cfg: Config, *, gui: bool = False, seed: int = 0) -> None:
        from gws.app.wiring import SimSession, initial_policy, pose_limits

        self.cfg = cfg
        self.session = SimSession(cfg, gui=gui, seed=seed, objects=None)
        self.session.start()
        self.robot, self.world = self.session.robot, self.session.world
        self.policy = initial_policy(cfg)
        self.clip = pose_limits(cfg)

    def place(self, spec: Any, rng: np.random.Generator) -> None:
        """The object at rest at a random pose inside the box, clear of the walls."""
        self.world.place_object_randomly(spec, rng)
        self.robot.clock.sleep(0.25)

    def grasp(self, pose: Any, mode: Any) -> Any:
        from gws.skills.interaction import run_grasp

        return run_grasp(self.robot, pose, mode, self.cfg.grasp, self.session.judge)

    def random_grasp(self, x: float, y: float, rng: np.random.Generator) -> Any:
        """A random grasp around (x, y), redrawn while the arm refuses the pose (fingers into a wall)."""
        for _ in range(MAX_DRAWS):
            pose, mode = self.policy(x, y, rng=rng)
            record = self.grasp(self.clip(pose), mode)
            if record.reachable:
                return record
        raise RuntimeError(f"no reachable random grasp around ({x:.3f}, {y:.3f}) in {MAX_DRAWS} draws")

    def run_object(self, spec: Any, n: int, flips: int, rng: np.random.Generator,
                   tick: Callable[[int], None] | None = None) -> ObjectResult:
        res = ObjectResult(spec.name, str(spec.set or ""), spec.material, 0, 0)
        t_sim, t_wall = self.robot.clock.now(), time.perf_counter()
        for k in range(n):
            self.place(spec, rng)
            state = self.world.save() if k < flips else None
            pos = self.world.object_pose()[0]
            record = self.random_grasp(float(pos[0]), float(pos[1]), rng)
            ok, pose, mode = bool(record.success), record.pose, record.mode
            res.grasps += 1
            res.successes += ok
            res.outcomes.append(ok)
            if state is not None:
                self.world.restore(state)
                j = rng.uniform(-1, 1, 4) * np.array([JITTER_XYZ, JITTER_XYZ, JITTER_XYZ, JITTER_YAW])
                again = self.grasp(pose.offset(*j), mode)
                self.world.discard(state)
                if again.reachable:
                    res.flip_trials += 1
                    res.flips += bool(again.success) != ok
            if tick is not None:
                tick(1 + (state is not None))
        res.sim_time_s = self.robot.clock.now() - t_sim
        res.wall_time_s = time.perf_counter() - t_wall
        return res

    def close(self) -> None:
        self.session.close()


def _object_seed(seed: int, index: int) -> np.random.Generator:
    return np.random.default_rng([seed, index])


def grasp_object(cfg: Config, spec: Any, index: int, n: int, flips: int, seed: int, gui: bool = False) -> ObjectResult:
    """The grasps of one object (``index`` in its set) on a fresh simulated robot: one runner unit."""
    import logging

    logging.getLogger("gws").setLevel(logging.WARNING)
    bench = GraspBench(cfg, gui=gui, seed=seed)
    try:
        return bench.run_object(spec, n, flips, _object_seed(seed, index))
    finally:
        bench.close()


def summarize(results: list[ObjectResult]) -> dict[str, Any]:
    def agg(rs: list[ObjectResult]) -> dict[str, Any]:
        g = sum(r.grasps for r in rs)
        s = sum(r.successes for r in rs)
        ft = sum(r.flip_trials for r in rs)
        fl = sum(r.flips for r in rs)
        return {"objects": len(rs), "grasps": g, "successes": s, "success_rate": s / g if g else None,
                "flip_trials": ft, "flips": fl, "flip_rate": fl / ft if ft else None}

    groups = sorted({r.group for r in results if r.group})
    return {"all": agg(results), **{f"set {g}": agg([r for r in results if r.group == g]) for g in groups}}


def grasps_main(args: argparse.Namespace, console: Console) -> int:
    from gws.sim_backend.object_set import load_object_set
    from gws.sim_backend.spawn import check_object_set

    cfg = load_config(args.config, overrides=args.set)
    objects = check_object_set(load_object_set(args.objects or cfg.sim.objects))  # all of it, before a grasp
    specs = list(objects.objects)
    if args.only:
        wanted = set(args.only.split(","))
        unknown = wanted - {s.name for s in specs}
        if unknown:
            raise ValueError(f"--only: no object named {', '.join(sorted(unknown))} in set {objects.name}")
        specs = [s for s in specs if s.name in wanted]
    seed = cfg.sim.seed if args.seed is None else args.seed
    per_object = args.n + min(args.flips, args.n)
    t0 = time.perf_counter()
    runner = _runner(args)
    with Progress(*_columns("grasps"), console=console, transient=False) as progress:
        task = progress.add_task(f"{objects.name} on {runner.label}", total=per_object * len(specs))
        index = {s.name: i for i, s in enumerate(objects.objects)}
        calls = [(cfg, s, index[s.name], args.n, args.flips, seed, args.gui) for s in specs]
        results = run_units(grasp_object, calls, runner, on_result=lambda i, r: progress.advance(task, per_object))
    wall = time.perf_counter() - t0
    table = Table(title=f"random grasps on {objects.name} ({args.n} per object, seed {seed})")
    for col in ("object", "set", "material", "success", "flip"):
        table.add_column(col)
    for r in results:
        flip = f"{r.flips}/{r.flip_trials}" if r.flip_trials else "-"
        table.add_row(r.name, r.group or "-", r.material, f"{r.successes}/{r.grasps} ({100 * r.success_rate:.0f} %)",
                      flip)
    console.print(table)
    summary = summarize(results)
    for name, s in summary.items():
        flip = f", flip rate {100 * s['flip_rate']:.1f} % ({s['flips']}/{s['flip_trials']})" if s["flip_trials"] else ""
        console.print(f"{name}: success {100 * s['success_rate']:.1f} % ({s['successes']}/{s['grasps']}){flip}")
    n_int = sum(r.grasps + r.flip_trials for r in results)
    console.print(f"{n_int} grasp interactions in {wall:.1f} s wall ({n_int / wall:.2f}/s)")
    if args.report:
        report = {"command": args.command_line, "objects": str(objects.path), "set": objects.name,
                  "n": args.n, "flips": args.flips, "seed": seed,
                  "config": cfg.source, "wall_time_s": wall, "summary": summary,
                  "per_object": [{**asdict(r), "success_rate": r.success_rate,
                                  "flip_rate": r.flip_rate if r.flip_trials else None} for r in results]}
        write_json(args.report, report)
    return 0


def localize_episode(cfg: Config, objects: str | None, seed: int, i: int, gui: bool = False,
                     plot: bool = False) -> tuple[dict[str, Any], dict[str, Any] | None]:
    """Touch localization alone in episode ``i`` on a fresh simulated robot (one runner unit, so its result
    depends on the seed and ``i`` only): the episode's row, and the arguments of its belief plot."""
    import logging

    import py_trees

    from gws.app.wiring import SimSession, episode_rng, tree_parts
    from gws.behaviors.scan import ScanWorkspace

    logging.getLogger("gws").setLevel(logging.WARNING)
    session = SimSession(cfg, gui=gui, seed=seed, objects=objects)
    session.start()
    try:
        rng = episode_rng(seed, i)
        py_trees.blackboard.Blackboard.clear()
        truth = session.begin_episode(i, rng)
        parts = tree_parts(cfg)
        scan = ScanWorkspace(parts.scan, parts.make_filter, parts.box_center, parts.box_size,
                             parts.floor_z, parts.probe)
        scan.setup(robot=session.robot, rng=rng)
        t0 = session.robot.clock.now()
        while True:
            scan.tick_once()
            if scan.status is not py_trees.common.Status.RUNNING:
                break
            session.robot.clock.sleep(1.0 / cfg.run.tick_hz)
        if scan.status is not py_trees.common.Status.SUCCESS:
            raise RuntimeError(f"episode {i}: the scan failed: {scan.feedback_message}")
        ex, ey = scan.bb.estimate
        now = session.world.object_pose()[0]
        err = float(np.hypot(ex - now[0], ey - now[1]))  # where the object is when the grasp comes
        mx, my = scan.pf.mode_estimate()
        err_mode = float(np.hypot(mx - now[0], my - now[1]))
        moved = float(np.hypot(now[0] - truth.xy[0], now[1] - truth.xy[1]))
        hits = sum(p["contact"] is not None for p in scan.bb.probes)
        spec = session.object_set.objects[i % len(session.object_set.objects)]
        row = {"episode": i, "object": truth.name, "group": truth.group, "error_m": err,
               "shape_class": shape_class(session.world, spec),
               "error_xy_m": [float(ex - now[0]), float(ey - now[1])], "mode_error_m": err_mode,
               "pushed_m": moved, "spread_m": float(scan.bb.spread), "scans": len(scan.bb.probes),
               "contacts": hits, "skipped": scan.skipped, "sim_time_s": session.robot.clock.now() - t0}
        figure = None
        if plot:
            figure = {"probes": list(scan.bb.probes), "beliefs": list(scan.bb.beliefs),
                      "box_center": parts.box_center, "box_size": parts.box_size,
                      "true_xy": (float(now[0]), float(now[1])),
                      "title": f"episode {i}: {truth.name}, error {100 * err:.1f} cm", "start_xy": truth.xy}
        return row, figure
    finally:
        session.close()


LIGHT_KG, ELONGATED = 0.1, 2.0
"""Shape classes for the localization figures: lighter than 0.1 kg is ``light`` (it slides or topples
under the probe); else a footprint at least twice as long as wide is ``elongated``; else ``round``."""
SHAPE_CLASSES = ("round", "elongated", "light")


def shape_class(world: Any, spec: Any) -> str:
    """The object's class (:data:`LIGHT_KG`) from its mass and its footprint at yaw 0 (the object is placed
    anew at the box centre to measure it: call it after the episode)."""
    cx, cy = world.workspace.center
    placed = world.place_object(spec, cx, cy, 0.0)
    lo, hi = world.client.getAABB(placed.body_id)
    mass = float(world.client.getDynamicsInfo(placed.body_id, -1)[0])
    lx, ly = hi[0] - lo[0], hi[1] - lo[1]
    if mass < LIGHT_KG:
        return "light"
    return "elongated" if max(lx, ly) >= ELONGATED * max(min(lx, ly), 1e-6) else "round"


def shape_classes(cfg: Config, objects: Any, episodes: int) -> dict[str, str]:
    """The :func:`shape_class` of each object that ``episodes`` episodes on the set ``objects`` meet (episode
    i the object i modulo the set's size), measured in a world of their own (so the run's scene and its
    physics are left as they are); loading an object is most of the cost, so only those met are."""
    from gws.sim_backend.world import SimWorld

    specs = objects.objects[:episodes]
    world = SimWorld(cfg.physics, cfg.workspace)
    try:
        return {spec.name: shape_class(world, spec) for spec in specs}
    finally:
        world.close()


def class_figures(rows: list[dict[str, Any]], key: str = "error_m") -> dict[str, dict[str, float]]:
    """Per shape class present: episodes, and the mean, median and 90th percentile of ``key``."""
    out = {}
    for c in SHAPE_CLASSES:
        v = np.array([r[key] for r in rows if r.get("shape_class") == c])
        if len(v):
            out[c] = {"episodes": int(len(v)), "mean_m": float(v.mean()), "median_m": float(np.median(v)),
                      "p90_m": float(np.percentile(v, 90))}
    return out


def localize_main(args: argparse.Namespace, console: Console) -> int:
    """Touch localization alone (the tree's Scan stage) on objects at random poses: the error per episode,
    each episode on a fresh simulated robot (the same result for the same seed whatever the workers)."""
    from gws.sim_backend.object_set import load_object_set
    from gws.sim_backend.spawn import check_object_set

    cfg = load_config(args.config, overrides=args.set)
    check_object_set(load_object_set(args.objects or cfg.sim.objects))  # all of it, before an episode
    seed = cfg.sim.seed if args.seed is None else args.seed
    runner = _runner(args)
    calls = [(cfg, args.objects, seed, i, args.gui, args.plots is not None)
             for i in range(args.start, args.start + args.episodes)]
    with Progress(*_columns("episodes"), console=console) as progress:
        task = progress.add_task(f"localize on {runner.label}", total=args.episodes)
        done = run_units(localize_episode, calls, runner, on_result=lambda i, r: progress.advance(task))
    rows = [row for row, _ in done]
    if args.plots:
        from gws.app.plots import plot_beliefs

        for row, plot in done:
            plot_beliefs(args.plots / f"localize_{row['episode']:04d}.png", **plot)
    table = Table(title=f"touch localization ({cfg.scan.pattern}, {cfg.scan.n_scans} scans, seed {seed})")
    for col in ("#", "object", "error", "spread", "pushed", "contacts", "skipped"):
        table.add_column(col)
    for r in rows:
        table.add_row(str(r["episode"]), r["object"], f"{100 * r['error_m']:.1f} cm", f"{100 * r['spread_m']:.1f} cm",
                      f"{100 * r['pushed_m']:.1f} cm", f"{r['contacts']}/{r['scans']}", str(r["skipped"]))
    console.print(table)
    errs = np.array([r["error_m"] for r in rows])
    console.print(f"mean error {100 * errs.mean():.2f} cm, median {100 * np.median(errs):.2f} cm, "
                  f"90th percentile {100 * np.percentile(errs, 90):.2f} cm over {len(rows)} episodes")
    by_class = class_figures(rows)
    for c, v in by_class.items():
        console.print(f"  {c}: mean {100 * v['mean_m']:.2f} cm, median {100 * v['median_m']:.2f} cm, "
                      f"90th percentile {100 * v['p90_m']:.2f} cm over {v['episodes']} episodes")
    modes = np.array([r["mode_error_m"] for r in rows])
    console.print(f"main-mode estimate instead of the mean: mean error {100 * modes.mean():.2f} cm, "
                  f"median {100 * np.median(modes):.2f} cm, "
                  f"90th percentile {100 * np.percentile(modes, 90):.2f} cm")
    if args.report:
        summary = {"mean_error_m": float(errs.mean()), "median_error_m": float(np.median(errs)),
                   "p90_error_m": float(np.percentile(errs, 90)), "by_class": by_class}
        write_json(args.report, {"command": args.command_line, "objects": args.objects or cfg.sim.objects,
                                 "config": cfg.source, "seed": seed, "pattern": cfg.scan.pattern,
                                 "n_scans": cfg.scan.n_scans, "summary": summary, "episodes": rows})
    return 0


def _runner(args: argparse.Namespace) -> Runner:
    """``--jobs`` local processes, or the Ray cluster of ``--ray``; ``--gui`` runs in this process."""
    if args.gui:
        return Runner(jobs=1)
    return Runner(jobs=args.jobs, ray_address=args.ray)


def _add_runner_arguments(ap: argparse.ArgumentParser, unit: str) -> None:
    ap.add_argument("--jobs", type=int, default=1, help=f"worker processes, one {unit} each (default 1)")
    ap.add_argument("--ray", metavar="ADDRESS", help=f"run the {unit}s as tasks on a Ray cluster (HOST:PORT or auto; "
                                                     "docs/cluster.md)")


def _columns(unit: str) -> list:
    return [TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TextColumn(unit),
            TimeElapsedColumn(), TextColumn("eta"), TimeRemainingColumn()]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="gws-sim", description="Tools on the simulated robot.")
    sub = ap.add_subparsers(dest="command", required=True)
    g = sub.add_parser("grasps", help="random grasps per object of an object set: success and flip rates")
    g.add_argument("--objects", help="object set: shipped name (train, validation, test, set_a, set_b) or a YAML file")
    g.add_argument("-n", type=int, default=20, help="random grasps per object (default 20)")
    g.add_argument("--flips", type=int, default=0,
                   help="re-run this many of each object's grasps with 1 mm / 1 deg jitter (flip rate)")
    g.add_argument("--only", help="comma-separated object names of the set to run")
    g.add_argument("--seed", type=non_negative_int, help="seed (default: sim.seed of the config)")
    _add_runner_arguments(g, "object")
    g.add_argument("--gui", action="store_true", help="watch in the pybullet GUI (forces --jobs 1, no --ray)")
    add_config_options(g)
    g.add_argument("--report", type=Path, help="write the figures as JSON to this file")
    loc = sub.add_parser("localize", help="touch localization alone: error of the estimate per episode")
    loc.add_argument("--objects", help="object set: shipped name or a YAML file")
    loc.add_argument("--episodes", type=int, default=20)
    loc.add_argument("--start", type=non_negative_int, default=0,
                     help="index of the first episode (default 0): with the same seed, episode i is the same object "
                          "at the same pose in any run")
    loc.add_argument("--plots", type=Path, help="write the belief after each scan per episode (PNG) here")
    loc.add_argument("--seed", type=non_negative_int, help="seed (default: sim.seed of the config)")
    _add_runner_arguments(loc, "episode")
    loc.add_argument("--gui", action="store_true", help="watch in the pybullet GUI (forces --jobs 1, no --ray)")
    add_config_options(loc)
    loc.add_argument("--report", type=Path, help="write the figures as JSON to this file")
    args = ap.parse_args(argv)
    args.command_line = shlex.join(["gws-sim", *(sys.argv[1:] if argv is None else argv)])
    console = make_console()
    try:
        if args.command == "localize":
            if args.episodes < 1 or args.jobs < 1:
                ap.error("--episodes and --jobs must be >= 1")
            return localize_main(args, console)
        if args.n < 1 or args.flips < 0 or args.jobs < 1:
            ap.error("-n and --jobs must be >= 1 and --flips >= 0")
        return grasps_main(args, console)
    except (ConfigError, RunnerError, ValueError) as e:
        make_console(stderr=True).print(f"gws-sim: {e}", markup=False, highlight=False)
        return 2


if __name__ == "__main__":
    sys.exit(main())
