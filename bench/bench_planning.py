"""Benchmark of the Fetch motion planners (``python bench/bench_planning.py``): RRTConnect (OMPL) against our
EST on the same queries, and the cost of a collision check.

Scene: the default box and table of ``config.yaml`` with the sim_fetch set-up (base at x = 0.08 m, torso
0.38 m, the table's edge at x = 0.35 m). Queries, the ones the arm really plans (``MotionPlanner.plan``,
check mode ``transit``, the keep-out block over the box):

- ``box``: from above one grasp pose to above another, both at the transit height (the hand crossing the
  box between grasps and scan lines);
- ``tuck``: from the stow posture to above a grasp pose, *without* the scripted untuck (the narrow way
  out of the tuck, which is why the arm uses the script).

Per planner and query set: the success rate within the time limit, the median planning time of the
successes (OMPL's solve or our EST loop, before simplification), the median number of collision checks
(simplification included) and the mean cost of one check. The EST/RRTConnect ratio is of the medians.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from gws.app.config import load_config
from gws.hal.types import GraspPose
from gws.planners.kinematics import HOME, STOW, FetchKinematics
from gws.planners.motion import KEEPOUT_MARGIN, MotionPlanner, PlannerSettings, PlanningError, box_scene
from gws.sim_backend.fetch_model import planning_robot

TRANSIT_Z = 0.917


def grasp_poses(n: int, rng: np.random.Generator) -> list[GraspPose]:
    return [GraspPose(float(rng.uniform(0.57, 0.83)), float(rng.uniform(-0.07, 0.07)), TRANSIT_Z,
                      float(rng.uniform(-np.pi, np.pi))) for _ in range(n)]


def run(planner: str, queries: list[tuple[np.ndarray, np.ndarray]], repeats: int, time_limit: float,
        seed: int) -> dict[str, float]:
    cfg = load_config()
    kin = FetchKinematics(0.38, (0.08, 0.0))
    mp = MotionPlanner(kin, planning_robot(), box_scene(cfg.workspace, 0.35, 1.4, 1.2),
                       PlannerSettings(planner=planner, time_limit=time_limit, attempts=1, seed=seed))
    mp.collision.set_keepout(TRANSIT_Z - mp.finger_depth - KEEPOUT_MARGIN)
    times, checks, check_us, ok, n = [], [], [], 0, 0
    try:
        for start, goal in queries:
            for _ in range(repeats):
                n += 1
                try:
                    r = mp.plan(start, goal, "transit")
                except PlanningError:
                    continue
                ok += 1
                times.append(r.plan_s)
                checks.append(r.checks)
                check_us.append(1e6 * r.check_s / max(r.checks, 1))
    finally:
        mp.close()
    return {"success": ok / n if n else 0.0, "median_ms": 1e3 * statistics.median(times) if times else float("nan"),
            "checks": statistics.median(checks) if checks else float("nan"),
            "check_us": statistics.mean(check_us) if check_us else float("nan"), "n": n}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--queries", type=int, default=10, help="pose pairs per query set")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--time-limit", type=float, default=1.0, help="s per planning call")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    cfg = load_config()
    kin = FetchKinematics(0.38, (0.08, 0.0))
    rng = np.random.default_rng(args.seed)
    helper = MotionPlanner(kin, planning_robot(), box_scene(cfg.workspace, 0.35, 1.4, 1.2), PlannerSettings())
    helper.collision.set_keepout(TRANSIT_Z - helper.finger_depth - KEEPOUT_MARGIN)
    above = [helper.ik(p, np.array(HOME), "transit") for p in grasp_poses(args.queries + 1, rng)]
    helper.close()
    sets = {"box": list(zip(above[:-1], above[1:], strict=True)),
            "tuck": [(np.array(STOW), q) for q in above[: args.queries]]}
    print(f"{args.queries} queries x {args.repeats} repeats per set, {args.time_limit:g} s limit per call")
    print(f"{'set':<6}{'planner':<12}{'success':>9}{'median ms':>11}{'checks':>9}{'us/check':>10}")
    medians: dict[tuple[str, str], float] = {}
    for name, queries in sets.items():
        for planner in ("rrtconnect", "est"):
            t0 = time.perf_counter()
            row = run(planner, queries, args.repeats, args.time_limit, args.seed)
            medians[(name, planner)] = row["median_ms"]
            print(f"{name:<6}{planner:<12}{100 * row['success']:>8.0f}%{row['median_ms']:>11.1f}{row['checks']:>9.0f}"
                  f"{row['check_us']:>10.1f}   ({time.perf_counter() - t0:.1f} s)")
    for name in sets:
        ratio = medians[(name, "est")] / medians[(name, "rrtconnect")]
        print(f"{name}: EST / RRTConnect median planning time = {ratio:.1f}")


if __name__ == "__main__":
    main()
