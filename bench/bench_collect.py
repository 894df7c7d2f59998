"""Benchmark of data collection (``python bench/bench_collect.py``).

Collects one slice of the protocol (a few objects of each set, the defaults otherwise: frames, camera,
grasp timings) three ways, in the same run:

1. in this process with every ``stepSimulation`` timed: the *raw* simulation rate of these interactions
   (interactions per second of physics stepping alone) and the collection rate of one core;
2. through ``gws.app.collection.collect`` with 1 worker process (start-up, HDF5 writing included);
3. the same with 2 worker processes: the scaling ratio against 1.

It prints interactions/s per worker against the raw rate (ratio), the 1 -> 2 worker scaling, and the
time the full default protocol would take on 2 workers at the measured rate. Targets: >= 5 interactions/s
per core; the full protocol (about 7,800 interactions) in under 30 minutes on 2 cores; physics (``stepSimulation``)
at least 90 % of the in-process collection's time (issue 15).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from _timing import StepTimer

from gws.app.collection import ShardCollector, collect
from gws.app.config import load_config
from gws.data.plan import make_plan

SLICE = """
collect:
  set1: {{only: [lego-brick, metal-cylinder, plush-roll, glass-vial, random-041, ceramic-bowl],
          grasps: [{n}, {n}], regrasps: [1, 1]}}
  set2: {{only: [jenga-block, rubber-block], grasps: [{n}, {n}], regrasps: [2, 3]}}
  shard_episodes: {per_shard}
"""
TARGET_RATE = 5.0
TARGET_FULL_S = 30 * 60
TARGET_PHYSICS = 0.90


def raw_rate(cfg, seed: int) -> tuple[int, float, float]:  # noqa: ANN001
    """(interactions, wall s, stepSimulation s) of the slice collected in this process."""
    interactions, wall, stepping = 0, 0.0, 0.0
    for shard in make_plan(cfg, seed):
        collector = ShardCollector(cfg, shard)
        timer = StepTimer(collector.world.client)
        t0 = time.perf_counter()
        try:
            for ep in shard.episodes:
                interactions += len(collector.episode(ep).interactions)
        finally:
            wall += time.perf_counter() - t0
            stepping += timer.seconds
            collector.close()
    return interactions, wall, stepping


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("-n", type=int, default=4, help="initial grasps per object of the slice")
    ap.add_argument("--seed", type=int, default=11)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        overlay = Path(tmp) / "slice.yaml"
        overlay.write_text(SLICE.format(n=args.n, per_shard=max(1, args.n // 2)))
        cfg = load_config(overlay)
        plan = make_plan(cfg, args.seed)
        n_int = sum(s.interactions for s in plan)
        print(f"slice: {len(plan)} shards, {n_int} interactions ({args.n} initial grasps per object)")

        got, wall, stepping = raw_rate(cfg, args.seed)
        assert got == n_int, (got, n_int)
        raw = n_int / stepping
        in_proc = n_int / wall
        print(f"in process:  {in_proc:5.2f} interactions/s; raw stepSimulation rate {raw:5.2f}/s; "
              f"ratio {in_proc / raw:.2f} (overhead above physics {100 * (wall - stepping) / stepping:.0f} %)")
        share = stepping / wall
        print(f"physics share of the in-process time: {100 * share:.1f} % (target >= {100 * TARGET_PHYSICS:.0f} %): "
              f"{'PASS' if share >= TARGET_PHYSICS else 'FAIL'}")

        rates = {}
        for workers in (1, 2):
            out = Path(tmp) / f"w{workers}"
            t0 = time.perf_counter()
            collect(cfg, out, args.seed, workers=workers)
            dt = time.perf_counter() - t0
            rates[workers] = n_int / dt
            print(f"{workers} worker{'s' if workers > 1 else ' '}:   {rates[workers]:5.2f} interactions/s in all, "
                  f"{rates[workers] / workers:5.2f} per worker; vs raw {rates[workers] / workers / raw:.2f}")
        scaling = rates[2] / rates[1]
        print(f"scaling 1 -> 2 workers: x{scaling:.2f}")
        full = sum(s.interactions for s in make_plan(load_config(), 0))
        eta = full / rates[2]
        print(f"full default protocol: {full} interactions -> {eta / 60:.1f} min on 2 workers at this rate")
        ok_rate = rates[1] >= TARGET_RATE
        print(f"per core >= {TARGET_RATE:g}/s: {'PASS' if ok_rate else 'FAIL'} ({rates[1]:.2f}); "
              f"full protocol < {TARGET_FULL_S // 60} min: {'PASS' if eta < TARGET_FULL_S else 'FAIL'}")


if __name__ == "__main__":
    main()
