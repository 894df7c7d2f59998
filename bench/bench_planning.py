"""Benchmark of the Fetch motion planners (``python bench/bench_planning.py [--torso 0.30]``): RRTConnect
(OMPL) against our EST on the same queries, the cost of a collision check, and the time of a whole
``move_to``.

Scene: the default box and table of ``config.yaml`` with the sim_fetch set-up (base at x = 0.08 m, torso
``--torso``, default 0.38 m, the table's edge at x = 0.35 m). Planning queries, the ones the arm really
plans (``MotionPlanner.plan``, check mode ``transit``, the keep-out block over the box):

- ``box``: from above one grasp pose to above another, both at the transit height (the hand crossing the
  box between grasps and scan lines);
- ``tuck``: from the stow posture to above a grasp pose: the way out of the tuck, a narrow passage (the
  arm has no scripted untuck: ``move_to`` plans this transit like any other).

Per planner and query set: the success rate within the time limit, the median planning time of the
successes (OMPL's solve or our EST loop, before simplification), the median number of collision checks
(simplification included) and the mean cost of one check. The EST/RRTConnect ratio is of the medians.

Then whole ``MotionPlanner.move_to`` calls, as ``sim_fetch`` makes them (its default planning attempts,
speed and yaw rate; the same time limit): ``box`` from one grasp pose (in the box, below the transit
height) to another (straight up, the planned transit, straight down), ``tuck`` from the stow posture to
a grasp pose. Per planner and set: the success rate and the median, fastest and slowest wall time of
the successful calls (IK, the straight lines, planning, simplification and timing).
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from gws.app.config import SafetyConfig, SimFetchArmConfig, load_config
from gws.description.fetch import HOME, STOW
from gws.hal.types import GraspPose
from gws.planners.collision import box_scene, planning_robot
from gws.planners.kinematics import FetchKinematics
from gws.planners.motion import KEEPOUT_MARGIN, MotionPlanner, PlannerSettings, PlanningError

TRANSIT_Z = 0.917
"""m: sim_fetch's transit height of the palm underside over the default box (the open fingertips 2 cm over
the walls)."""
GRASP_Z = (0.83, 0.90)
"""m: the palm-underside heights of the move_to goals (the random grasps' range, below the transit)."""


def grasp_poses(n: int, rng: np.random.Generator, z: float | tuple[float, float] = TRANSIT_Z) -> list[GraspPose]:
    """``n`` random poses over the box at height ``z`` (or uniform in the range ``z``)."""
    out = []
    for _ in range(n):
        x, y = float(rng.uniform(0.57, 0.83)), float(rng.uniform(-0.07, 0.07))
        h = z if isinstance(z, float) else float(rng.uniform(*z))  # a fixed height draws nothing
        out.append(GraspPose(x, y, h, float(rng.uniform(-np.pi, np.pi))))
    return out


def reachable(mp: MotionPlanner, n: int, rng: np.random.Generator, z: float | tuple[float, float],
              mode: str) -> tuple[list[GraspPose], list[np.ndarray]]:
    """``n`` random poses (:func:`grasp_poses`) that the arm reaches free of collision in ``mode``, and
    their postures; poses without one are drawn again (and counted in a printed note)."""
    poses: list[GraspPose] = []
    postures: list[np.ndarray] = []
    dropped = 0
    while len(poses) < n:
        (pose,) = grasp_poses(1, rng, z)
        try:
            postures.append(mp.ik(pose, np.array(HOME), mode))
        except PlanningError:
            dropped += 1
            if dropped > 20 * n:
                raise SystemExit(f"torso {mp.kin.torso_height:g} m: too few poses over the box reached") from None
            continue
        poses.append(pose)
    if dropped:
        print(f"note: {dropped} drawn poses at z {z} had no collision-free posture ({mode}) and were drawn again")
    return poses, postures


def planner_for(torso: float, settings: PlannerSettings) -> MotionPlanner:
    cfg = load_config()
    kin = FetchKinematics(torso, (0.08, 0.0))
    return MotionPlanner(kin, planning_robot(), box_scene(cfg.workspace, 0.35, 1.4, 1.2), settings)


def run(planner: str, queries: list[tuple[np.ndarray, np.ndarray]], repeats: int, time_limit: float,
        seed: int, torso: float) -> dict[str, float]:
    mp = planner_for(torso, PlannerSettings(planner=planner, time_limit=time_limit, attempts=1, seed=seed))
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


def run_move_to(planner: str, queries: list[tuple[np.ndarray, GraspPose]], repeats: int, time_limit: float,
                seed: int, torso: float) -> dict[str, float]:
    """Whole move_to calls from each start posture to each goal pose, as sim_fetch makes them."""
    arm, safety = SimFetchArmConfig(), SafetyConfig()
    mp = planner_for(torso, PlannerSettings(planner=planner, time_limit=time_limit, attempts=arm.planning_attempts,
                                            seed=seed))
    times, n = [], 0
    try:
        for q0, goal in queries:
            for _ in range(repeats):
                n += 1
                t0 = time.perf_counter()
                try:
                    mp.move_to(q0, goal, TRANSIT_Z, arm.speed, safety.max_yaw_rate)
                except PlanningError:
                    continue
                times.append(time.perf_counter() - t0)
    finally:
        mp.close()
    return {"success": len(times) / n if n else 0.0, "n": n,
            "median_s": statistics.median(times) if times else float("nan"),
            "min_s": min(times, default=float("nan")), "max_s": max(times, default=float("nan"))}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--queries", type=int, default=10, help="pose pairs per query set")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--time-limit", type=float, default=1.0, help="s per planning call")
    ap.add_argument("--torso", type=float, default=0.38, help="torso height, m (sim_fetch's default 0.38)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    helper = planner_for(args.torso, PlannerSettings())
    helper.collision.set_keepout(TRANSIT_Z - helper.finger_depth - KEEPOUT_MARGIN)
    _, above = reachable(helper, args.queries + 1, rng, TRANSIT_Z, "transit")
    helper.collision.set_keepout(None)
    goals, at_goal = reachable(helper, args.queries + 1, rng, GRASP_Z, "descent")
    helper.close()
    sets = {"box": list(zip(above[:-1], above[1:], strict=True)),
            "tuck": [(np.array(STOW), q) for q in above[: args.queries]]}
    print(f"torso {args.torso:g} m; {args.queries} queries x {args.repeats} repeats per set, "
          f"{args.time_limit:g} s limit per call")
    print(f"{'set':<6}{'planner':<12}{'success':>9}{'median ms':>11}{'checks':>9}{'us/check':>10}")
    medians: dict[tuple[str, str], float] = {}
    for name, queries in sets.items():
        for planner in ("rrtconnect", "est"):
            t0 = time.perf_counter()
            row = run(planner, queries, args.repeats, args.time_limit, args.seed, args.torso)
            medians[(name, planner)] = row["median_ms"]
            print(f"{name:<6}{planner:<12}{100 * row['success']:>8.0f}%{row['median_ms']:>11.1f}{row['checks']:>9.0f}"
                  f"{row['check_us']:>10.1f}   ({time.perf_counter() - t0:.1f} s)")
    for name in sets:
        ratio = medians[(name, "est")] / medians[(name, "rrtconnect")]
        print(f"{name}: EST / RRTConnect median planning time = {ratio:.1f}")

    moves = {"box": list(zip(at_goal[:-1], goals[1:], strict=True)),
             "tuck": [(np.array(STOW), g) for g in goals[: args.queries]]}
    print(f"\nwhole move_to calls ({SimFetchArmConfig().planning_attempts} attempts of {args.time_limit:g} s, "
          f"goals at z {GRASP_Z[0]:g}-{GRASP_Z[1]:g} m, transit at {TRANSIT_Z:g} m)")
    print(f"{'set':<6}{'planner':<12}{'success':>9}{'median s':>10}{'min s':>8}{'max s':>8}")
    for name, calls in moves.items():
        for planner in ("rrtconnect", "est"):
            t0 = time.perf_counter()
            row = run_move_to(planner, calls, args.repeats, args.time_limit, args.seed, args.torso)
            print(f"{name:<6}{planner:<12}{100 * row['success']:>8.0f}%{row['median_s']:>10.3f}{row['min_s']:>8.3f}"
                  f"{row['max_s']:>8.3f}   ({time.perf_counter() - t0:.1f} s)")


if __name__ == "__main__":
    main()
