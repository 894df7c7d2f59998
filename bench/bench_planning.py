"""Benchmark of the Fetch motion planners (``python bench/bench_planning.py [--torso 0.30]``): RRTConnect
(OMPL) against our EST on the same queries, the cost of a collision check, and the time of a whole
``move_to``. Baselines measured in the same run: OMPL's one-tree EST at OMPL's range (``est-1tree``, the
EST before the bidirectional one) and the collision check without pruned pairs (``pruned=False``).

Scene: the default box and table of ``config.yaml`` with the sim_fetch set-up (base at x = 0.08 m, torso
``--torso``, default 0.38 m, the table's edge at x = 0.35 m). Planning queries, the ones the arm really
plans (``MotionPlanner.plan``, check mode ``transit``, the keep-out block over the box):

- ``box``: from above one grasp pose to above another, both at the transit height (the hand crossing the
  box between grasps and scan lines);
- ``tuck``: from the stow posture to above a grasp pose: the way out of the tuck, a narrow passage (the
  arm has no scripted untuck: ``move_to`` plans this transit like any other).

Per planner and query set: the success rate within the time limit (one attempt), the median planning time
of the successes (OMPL's solve or our EST loop, before simplification), the 90th percentile over all
calls (a failed call counts as longer than the limit: ``>1000``), the median number of collision checks
(simplification included) and the mean cost of one check. The ratios are of the medians.

The collision check alone: the same random postures (over the box, keep-out block set, ``transit``) on
the pruned model and on one that computes every pair, in alternating blocks; the mean per check and the
answers (which must agree).

Then whole ``MotionPlanner.move_to`` calls, as ``sim_fetch`` makes them (its default planning attempts,
speed and yaw rate; the same time limit): ``box`` from one grasp pose (in the box, below the transit
height) to another (straight up, the planned transit, straight down), ``tuck`` from the stow posture to
a grasp pose. Per planner and set: the success rate and the median, fastest and slowest wall time of
the successful calls (IK, the straight lines, planning, simplification and timing).
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np

from gws.app.config import SafetyConfig, SimFetchArmConfig, load_config
from gws.description.fetch import HOME, STOW
from gws.hal.types import GraspPose
from gws.planners.collision import CollisionModel, box_scene, planning_robot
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


VARIANTS = {"rrtconnect": {"planner": "rrtconnect"}, "est": {"planner": "est"},
            "est-1tree": {"planner": "est", "est_trees": 1, "est_range": None}}
"""The planners compared: the two of ``PlannerSettings`` at their defaults, and OMPL's EST (the baseline)."""


def run(variant: str, queries: list[tuple[np.ndarray, np.ndarray]], repeats: int, time_limit: float,
        seed: int, torso: float) -> dict[str, float]:
    mp = planner_for(torso, PlannerSettings(time_limit=time_limit, attempts=1, seed=seed,
                                            **VARIANTS[variant]))  # type: ignore[arg-type]
    mp.collision.set_keepout(TRANSIT_Z - mp.finger_depth - KEEPOUT_MARGIN)
    times, checks, check_us, ok, n, every = [], [], [], 0, 0, []
    try:
        for start, goal in queries:
            for _ in range(repeats):
                n += 1
                try:
                    r = mp.plan(start, goal, "transit")
                except PlanningError:
                    every.append(float("inf"))
                    continue
                every.append(r.plan_s)
                ok += 1
                times.append(r.plan_s)
                checks.append(r.checks)
                check_us.append(1e6 * r.check_s / max(r.checks, 1))
    finally:
        mp.close()
    p90 = float(np.percentile(every, 90, method="higher")) if every else float("nan")
    return {"success": ok / n if n else 0.0, "median_ms": 1e3 * statistics.median(times) if times else float("nan"),
            "p90_ms": 1e3 * p90,
            "checks": statistics.median(checks) if checks else float("nan"),
            "check_us": statistics.mean(check_us) if check_us else float("nan"), "n": n}


def check_cost(torso: float, n: int, seed: int) -> dict[str, float]:
    """Mean µs per ``transit`` check of the pruned model and of the full one on the same ``n`` random
    postures (alternating blocks of 100), and how many answers differ."""
    mp = planner_for(torso, PlannerSettings())
    cfg = load_config()
    full = CollisionModel(mp.kin, planning_robot(), box_scene(cfg.workspace, 0.35, 1.4, 1.2), pruned=False)
    top = TRANSIT_Z - mp.finger_depth - KEEPOUT_MARGIN
    models = {"pruned": mp.collision, "full": full}
    qs = np.random.default_rng(seed).uniform(mp.kin.lower, mp.kin.upper, (n, 7))
    spent = dict.fromkeys(models, 0.0)
    answers: dict[str, list[bool]] = {k: [] for k in models}
    try:
        for cm in models.values():
            cm.set_keepout(top)
            cm.valid(qs[0])
        for k0 in range(0, n, 100):
            for name, cm in models.items():
                block = qs[k0:k0 + 100]
                t0 = time.perf_counter()
                answers[name] += [cm.valid(q, "transit") for q in block]
                spent[name] += time.perf_counter() - t0
    finally:
        mp.close()
        full.close()
    differ = sum(a != b for a, b in zip(answers["pruned"], answers["full"], strict=True))
    return {"pruned_us": 1e6 * spent["pruned"] / n, "full_us": 1e6 * spent["full"] / n, "differ": differ,
            "valid": float(np.mean(answers["full"]))}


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
    ap.add_argument("--checks", type=int, default=3000, help="random postures of the collision-check timing")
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
    cost = check_cost(args.torso, args.checks, args.seed)
    print(f"collision check ({args.checks} random postures, transit, {100 * cost['valid']:.0f} % valid): "
          f"{cost['pruned_us']:.1f} us pruned, {cost['full_us']:.1f} us every pair (baseline), "
          f"ratio {cost['pruned_us'] / cost['full_us']:.2f}; answers that differ: {cost['differ']}")
    print(f"\ntorso {args.torso:g} m; {args.queries} queries x {args.repeats} repeats per set, "
          f"{args.time_limit:g} s limit per call (one attempt)")
    print(f"{'set':<6}{'planner':<12}{'solved':>8}{'median ms':>11}{'p90 ms':>9}{'checks':>9}{'us/check':>10}")
    rows: dict[tuple[str, str], dict[str, float]] = {}
    for name, queries in sets.items():
        for variant in VARIANTS:
            t0 = time.perf_counter()
            row = rows[(name, variant)] = run(variant, queries, args.repeats, args.time_limit, args.seed, args.torso)
            over = ">" + format(1e3 * args.time_limit, "g")
            p90 = f"{row['p90_ms']:>9.1f}" if math.isfinite(row["p90_ms"]) else f"{over:>9}"
            print(f"{name:<6}{variant:<12}{100 * row['success']:>7.0f}%{row['median_ms']:>11.1f}{p90}"
                  f"{row['checks']:>9.0f}{row['check_us']:>10.1f}   ({time.perf_counter() - t0:.1f} s)")
    for name in sets:
        new, old, rrt = (rows[(name, v)] for v in ("est", "est-1tree", "rrtconnect"))
        print(f"{name}: median planning time EST / RRTConnect = {new['median_ms'] / rrt['median_ms']:.2f}, "
              f"EST / est-1tree (baseline) = {new['median_ms'] / old['median_ms']:.3f}; "
              f"solved {100 * new['success']:.0f} % against {100 * old['success']:.0f} %")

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
