"""Benchmark of the simulated robot (``python bench/bench_sim.py``).

Runs random grasp interactions (the ``gws-sim grasps`` loop: place the object, one random grasp around
it) on a few objects, timing every ``stepSimulation`` call separately from the rest. It prints, per
object and in all:

* physics steps per second of wall time of the whole loop, and of ``stepSimulation`` alone (the raw rate
  of the same scene, measured in the same run), and their ratio (physics steps at ``physics.timestep_hz``,
  ``physics.substeps`` of them per control tick);
* grasp interactions per second on this one process (= per core), target >= 5;
* the overhead of everything that is not ``stepSimulation`` (controllers, sensors, HAL, recording,
  object placement), as a fraction of the raw stepping time, target <= 10 % (issue 15).

With ``--breakdown`` it also splits the overhead, in a second run with every other pybullet call timed by name:
the queries and commands the devices make (contacts, joint and link states, motor commands, constraint
targets) against the Python around them, each as a share of the raw stepping time. The same run times the
simulated devices' step callbacks (``_timing.CallbackTimer``): the work at every physics step or tick, the
sensor model of each sample, and the rest of the loop, with the overhead that would be left were the per-step
device work free (a bound on what moving it into the physics server, e.g. a pybullet plugin, could give).

With ``--workers 2`` it also runs the loop in 2 processes at once and prints the scaling ratio. ``--config
FILE`` lays a file over the defaults, e.g. ``physics: {substeps: 1}`` for the devices at every physics step.
"""

from __future__ import annotations

import argparse
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np
from _timing import ApiTimer, CallbackTimer, StepTimer

from gws.app.config import load_config
from gws.app.sim_cli import GraspBench
from gws.sim_backend.object_set import load_object_set

OBJECTS = tuple(s.name for s in load_object_set("test").objects)
"""The shipped test set: 10 harder and 10 easier objects, so the mix of cheap misses and costly holds is
the one every command sees."""
TARGET_RATE = 5.0
TARGET_OVERHEAD = 0.10


@dataclass
class Timing:
    name: str
    grasps: int
    steps: int
    wall_s: float
    step_s: float

    @property
    def raw_steps_per_s(self) -> float:
        return self.steps / self.step_s

    @property
    def steps_per_s(self) -> float:
        return self.steps / self.wall_s

    @property
    def grasps_per_s(self) -> float:
        return self.grasps / self.wall_s

    @property
    def overhead(self) -> float:
        return (self.wall_s - self.step_s) / self.step_s


def measure(names: tuple[str, ...], n: int, seed: int, configs: tuple[str, ...] = (),
            timers: tuple[ApiTimer | CallbackTimer, ...] = ()) -> list[Timing]:
    cfg = load_config(list(configs))
    for t in timers:
        t.paused = True  # only the timed grasps count: not the start-up, not the warm-ups
    specs = {s.name: s for s in load_object_set("test").objects}
    bench = GraspBench(cfg, seed=seed)
    world = bench.world
    timer = StepTimer(world.client)
    out: list[Timing] = []
    try:
        for name in names:
            rng = np.random.default_rng([seed, len(out)])
            bench.run_object(specs[name], 1, 0, rng)  # warm-up: caches, first spawn
            for t in timers:
                t.paused = False
            timer.seconds, s0, t0 = 0.0, world.step_count, time.perf_counter()
            res = bench.run_object(specs[name], n, 0, rng)
            steps = (world.step_count - s0) * getattr(world, "substeps", 1)  # ticks -> physics steps
            out.append(Timing(name, res.grasps, steps, time.perf_counter() - t0, timer.seconds))
            for t in timers:
                t.paused = True
    finally:
        bench.close()
    return out


def _job(args: tuple[tuple[str, ...], int, int, tuple[str, ...]]) -> list[Timing]:
    return measure(*args)


def report(rows: list[Timing], title: str) -> Timing:
    print(f"\n{title}")
    print(f"{'object':<12} {'grasps':>6} {'steps/s':>9} {'raw steps/s':>12} {'ratio':>6} {'grasps/s':>9} "
          f"{'overhead':>9}")
    for r in rows:
        print(f"{r.name:<12} {r.grasps:>6} {r.steps_per_s:>9.0f} {r.raw_steps_per_s:>12.0f} "
              f"{r.steps_per_s / r.raw_steps_per_s:>6.2f} {r.grasps_per_s:>9.2f} {100 * r.overhead:>8.1f}%")
    tot = Timing("all", sum(r.grasps for r in rows), sum(r.steps for r in rows), sum(r.wall_s for r in rows),
                 sum(r.step_s for r in rows))
    print(f"{'all':<12} {tot.grasps:>6} {tot.steps_per_s:>9.0f} {tot.raw_steps_per_s:>12.0f} "
          f"{tot.steps_per_s / tot.raw_steps_per_s:>6.2f} {tot.grasps_per_s:>9.2f} {100 * tot.overhead:>8.1f}%")
    return tot


def breakdown(configs: tuple[str, ...], n: int, seed: int) -> None:
    """The overhead split two ways in one timed run: into the other pybullet calls, by name, and the Python
    around them; and into the devices' step callbacks, by device, and the rest of the loop."""
    cb = CallbackTimer()
    with ApiTimer().installed() as api, cb.installed():
        rows = measure(OBJECTS, n, seed, configs, (api, cb))
    wall, step, calls = sum(r.wall_s for r in rows), sum(r.step_s for r in rows), api.total
    print("\nthe overhead split (a second run with every other pybullet call and every device callback timed: "
          "about 0.3 us more per call), as a share of the raw stepping time")
    print(f"{'pybullet call':<32} {'calls':>9} {'us/call':>8} {'share':>7}")
    top = api.seconds.most_common(8)
    for name, sec in top:
        print(f"{name:<32} {api.calls[name]:>9} {1e6 * sec / api.calls[name]:>8.2f} {100 * sec / step:>6.1f}%")
    print(f"{'other calls':<32} {'':>9} {'':>8} {100 * (calls - sum(v for _, v in top)) / step:>6.1f}%")
    print(f"{'all pybullet calls':<32} {sum(api.calls.values()):>9} {'':>8} {100 * calls / step:>6.1f}%")
    print(f"{'Python (the rest of the loop)':<32} {'':>9} {'':>8} {100 * (wall - step - calls) / step:>6.1f}%")
    parts = cb.exclusive()
    per_sample = parts.pop("sensor model (per sample)")
    per_step = sum(parts.values())
    print("\nthe same run by where the time goes (pybullet calls included)")
    for key, sec in parts.items():
        print(f"  {key:<54} {100 * sec / step:>6.1f}%")
    print(f"{'the devices at every physics step (what a physics-server plugin could take)':<56} "
          f"{100 * per_step / step:>6.1f}%")
    print(f"{'the sensor model, once per sample':<56} {100 * per_sample / step:>6.1f}%")
    print(f"{'the rest (the grasp interaction, HAL, placements, sweeps, the loop)':<56} "
          f"{100 * (wall - step - per_step - per_sample) / step:>6.1f}%")
    print(f"{'overhead were the per-step device work free':<56} {100 * (wall - step - per_step) / step:>6.1f}%"
          f" (target <= {100 * TARGET_OVERHEAD:.0f} %)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("-n", type=int, default=5, help="timed grasps per object")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=1, help="also run this many processes at once")
    ap.add_argument("--breakdown", action="store_true",
                    help="also split the overhead into pybullet calls and Python, and by device callback "
                         "(a second, timed run)")
    ap.add_argument("--config", action="append", default=[], metavar="FILE",
                    help="a YAML file laid over the default config (again for several, in order)")
    args = ap.parse_args()
    configs = tuple(args.config)
    tot = report(measure(OBJECTS, args.n, args.seed, configs), "one process (one core)")
    ok_rate = tot.grasps_per_s >= TARGET_RATE
    ok_over = tot.overhead <= TARGET_OVERHEAD
    print(f"\ninteractions/s per core: {tot.grasps_per_s:.2f} (target >= {TARGET_RATE}): "
          f"{'PASS' if ok_rate else 'FAIL'}")
    print(f"overhead above raw stepSimulation: {100 * tot.overhead:.1f} % (target <= {100 * TARGET_OVERHEAD:.0f} %): "
          f"{'PASS' if ok_over else 'FAIL'}; physics {100 * tot.step_s / tot.wall_s:.1f} % of the loop's time")
    if args.breakdown:
        breakdown(configs, args.n, args.seed)
    if args.workers > 1:
        t0 = time.perf_counter()
        with ProcessPoolExecutor(args.workers) as pool:
            parts = list(pool.map(_job, [(OBJECTS, args.n, args.seed + 1 + w, configs)
                                         for w in range(args.workers)]))
        wall = time.perf_counter() - t0
        grasps = sum(r.grasps for p in parts for r in p)
        print(f"\n{args.workers} processes: {grasps / wall:.2f} interactions/s in all (including start-up), "
              f"scaling x{grasps / wall / tot.grasps_per_s:.2f} over one process")


if __name__ == "__main__":
    main()
