"""How long the fingers take to stop on the training objects (``python bench/bench_close.py``).

Random grasps of the ``gws-sim grasps`` policy (:class:`gws.app.sim_cli.GraspBench`: place the object at a
random pose, one random grasp around it) on the TRAINING set (``--objects train``, cycling through its objects),
with a close longer than the one shipped (``--close-s``, default 4 s) at ``--speed`` (the 3F's speed register).
From ``go_to(255)`` on, every control tick reads the gripper status, as the robot does. Per grasp:

* ``flags``: the time from which every finger's gDTx says it stopped (on a contact, a stall or its end-stop);
* ``still``: the time from which, besides, no finger position changes by more than 5 counts in 0.1 s until the
  end of the close (a finger squeezing at its torque limit follows a creeping or turning object).

It prints the percentiles of both over all grasps and over those that touched the object (a finger below 250
at the end of the close), the fraction settled by a few close times, and the slowest touching grasps. The
``grasp.close_s`` default is chosen from it (docs/simulator.md#the-grasp-interaction). Never run on the test
objects: the defaults must not be tuned on them.
"""

from __future__ import annotations

import argparse
import logging
import math
import time

import numpy as np

from gws.app.config import load_config
from gws.app.sim_cli import GraspBench
from gws.sim_backend.object_set import load_object_set

STILL_COUNTS, STILL_S = 5, 0.1
TOUCHED_BELOW = 250


def _settle_times(t: np.ndarray, pos: np.ndarray, stopped: np.ndarray, dt: float) -> tuple[float, float]:
    """(flags, still) of one close: ``t`` (N,) s since go_to, ``pos`` (N, 3) counts, ``stopped`` (N, 3) bool."""
    def last_change(moving: np.ndarray) -> float:
        if not moving.any():
            return 0.0
        last = int(np.nonzero(moving)[0][-1]) + 1
        return float(t[last]) if last < t.size else math.inf  # still moving at the end: never settled

    lag = max(1, int(round(STILL_S / dt)))
    flags = last_change(~stopped.all(axis=1))
    moving = np.any(np.abs(pos[lag:] - pos[:-lag]) > STILL_COUNTS, axis=1) | ~stopped[:-lag].all(axis=1)
    return flags, last_change(moving)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("-n", type=int, default=200, help="random grasps")
    ap.add_argument("--speed", type=int, default=255, help="the speed register of the close (0..255)")
    ap.add_argument("--close-s", type=float, default=4.0, help="the close measured (longer than the one shipped)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--objects", default="train", choices=["train", "validation"])
    args = ap.parse_args()
    logging.getLogger("gws").setLevel(logging.WARNING)
    cfg = load_config().with_overrides(grasp={"close_speed": args.speed, "close_s": args.close_s})
    specs = list(load_object_set(args.objects).objects)
    bench = GraspBench(cfg, seed=args.seed)
    g, w = bench.robot.gripper, bench.world
    trace: dict = {"on": False, "t0": 0.0, "rows": []}
    go_to = g.go_to

    def watched_go_to(position: int, speed: int = 255, force: int = 150) -> None:
        trace["on"] = position >= 255  # the release's go_to(0) ends the trace and keeps it
        if trace["on"]:
            trace["t0"], trace["rows"] = w.time, []
        go_to(position, speed, force)

    def sample() -> None:
        if trace["on"]:
            st = g.status()
            trace["rows"].append((w.time - trace["t0"], *(f.position for f in st.fingers),
                                  *(f.object.value != 0 for f in st.fingers)))

    g.go_to = watched_go_to
    w.add_post_step(sample)
    rng = np.random.default_rng(args.seed)
    flags, still, touched, names = [], [], [], []
    t_start = time.perf_counter()
    try:
        for k in range(args.n):
            spec = specs[k % len(specs)]
            bench.place(spec, rng)
            pos = bench.world.object_pose()[0]
            bench.random_grasp(float(pos[0]), float(pos[1]), rng)
            rows = np.array([r for r in trace["rows"] if r[0] <= args.close_s], np.float64)
            trace["on"] = False
            f, s = _settle_times(rows[:, 0], rows[:, 1:4], rows[:, 4:7] > 0.5, w.dt)
            flags.append(f)
            still.append(s)
            touched.append(bool((rows[-1, 1:4] < TOUCHED_BELOW).any()))
            names.append((spec.name, [int(x) for x in rows[-1, 1:4]]))
    finally:
        bench.close()
    flags_a, still_a, touch = np.array(flags), np.array(still), np.array(touched)
    print(f"speed {args.speed}, close {args.close_s:g} s, {args.n} random grasps on {args.objects} "
          f"({touch.sum()} touched the object), seed {args.seed}, {time.perf_counter() - t_start:.0f} s")
    qs = (50, 90, 95, 99, 100)
    for label, x in (("flags", flags_a), ("still", still_a)):
        for group, sel in (("all", np.ones_like(touch)), ("touched", touch)):
            if sel.any():
                pcts = (np.percentile(x[sel], q, method="higher") for q in qs)  # "inf": never settled
                print(f"  {label:<6} {group:<8} " + ", ".join(f"p{q} {v:.3f}" for q, v in zip(qs, pcts, strict=True))
                      + " s")
    for c in (1.5, 2.0, 2.5, 3.0, 3.5):
        print(f"  settled by {c:.1f} s: flags {np.mean(flags_a <= c):.3f} of all; "
              f"still {np.mean(still_a[touch] <= c) if touch.any() else float('nan'):.3f} of the touching")
    for i in sorted(np.nonzero(touch)[0], key=lambda i: -still_a[i])[:5]:
        print(f"  slowest touching: still {still_a[i]:.2f} s, flags {flags_a[i]:.2f} s, {names[i][0]} "
              f"{names[i][1]}")


if __name__ == "__main__":
    main()
