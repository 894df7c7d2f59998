"""Benchmark of the collection on the devices, through the emulators (``python bench/bench_real_collect.py``).

Runs the real collection (:mod:`gws.app.real_collection`, the code that runs on the robot) on the real
drivers against the device emulators with the simulator as the world (``config.emulated.yaml``, the
rehearsal ``gws-collect --emulated`` runs), a few objects x a few episodes of an initial grasp and one
re-grasp, and splits its wall time:

- the devices: ``robot.clock.sleep`` (on the simulated clock: the physics and the emulated devices advancing;
  on the robot: waiting for the devices) and the camera's frames (rendering; on the robot: the camera);
- the operator (placing each object) and the start-up (connecting, activating): not per grasp;
- gws's own time: the rest: the tree's ticks, the grasp skill, the lift test, the drivers' requests to the
  emulators (Modbus TCP, the DAQ frames: I/O that on the robot is mostly waiting for the wire, counted here
  as gws's time, so this is an upper bound; printed apart too), the frames' copies, writing the shards.

It prints, per grasp interaction (grasp, lift, label, put down), the robot time (what the devices take on
this config's timings), the wall time, the devices' and gws's own share, and the ratio of gws's own time to
its target: one interaction adds no more than 1 s of gws's own time to what the devices take (issue 29).
"""

from __future__ import annotations

import argparse
import functools
import tempfile
import time
from pathlib import Path
from typing import Any

import py_trees
import yaml
from py_trees.common import Status

from gws.app.config import load_config
from gws.app.emulated_collection import EmulatedWorld
from gws.app.real_collection import RealCollector
from gws.behaviors.scan import Localize

ROOT = Path(__file__).resolve().parent.parent
TARGET_OWN_S = 1.0
"""Seconds of gws's own time one interaction may add to the devices' time."""


class Split:
    """Wall seconds by part, from wrapped callables; a call inside another timed one counts to the outer."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}
        self.inside = False

    def wrap(self, obj: Any, name: str, part: str) -> None:
        fn = getattr(obj, name)

        @functools.wraps(fn)
        def timed(*args: Any, **kwargs: Any) -> Any:
            if self.inside:
                return fn(*args, **kwargs)
            self.inside, t = True, time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                self.inside = False
                self.seconds[part] = self.seconds.get(part, 0.0) + time.perf_counter() - t

        setattr(obj, name, timed)


def measure(objects: list[str], episodes: int, seed: int, out: Path, arm: str | None = None,
            camera: bool = True) -> dict[str, float]:
    """The split of one emulated collection of ``objects`` x ``episodes`` (one re-grasp each); ``arm`` another
    simulated arm type (``sim_fetch``: the Fetch with its planner and its paced motions)."""
    overlay: dict[str, Any] = {"collect": {"set1": {"only": objects, "grasps": [episodes, episodes],
                                                    "regrasps": [1, 1]}, "set2": {"grasps": [0, 0]}}}
    if arm is not None:
        overlay["arm"] = {"type": arm}
    if not camera:  # touch localization and the random grasp, as config.robot.yaml ships (camera: none)
        overlay.update(camera={"type": "none"}, policy={"initial": {"type": "random"}})
    path = out / "bench.yaml"
    path.write_text(yaml.safe_dump(overlay))
    cfg = load_config([ROOT / "config.emulated.yaml", path])
    world = EmulatedWorld(cfg, seed)
    robot, split = world.session.robot, Split()
    split.wrap(robot.clock, "sleep", "devices")
    if robot.camera is not None:
        split.wrap(robot.camera, "capture", "devices")
    for name in ("status", "go_to", "set_mode", "stop"):
        split.wrap(robot.gripper, name, "drivers")
    for name in ("read", "latest", "tare"):
        split.wrap(robot.sensors, name, "drivers")
    for name in ("move_to", "move_linear"):  # a planned arm plans in these (gws's own time, on the robot too)
        split.wrap(robot.arm, name, "arm commands")
    tick = py_trees.trees.BehaviourTree.tick
    scans: dict[int, Any] = {}

    def timed_tick(tree: Any, *args: Any, **kwargs: Any) -> Any:
        """A tick of the episode's tree while its touch localization runs counts to the localization (per
        episode, not part of a grasp interaction), every other tick to gws's own time."""
        if id(tree) not in scans:
            scans[id(tree)] = next((n for n in tree.root.iterate() if isinstance(n, Localize)), None)
        localize = scans[id(tree)]
        if localize is None or localize.status is Status.SUCCESS or split.inside:
            return tick(tree, *args, **kwargs)
        split.inside, t = True, time.perf_counter()
        try:
            return tick(tree, *args, **kwargs)
        finally:
            split.inside = False
            split.seconds["localization"] = split.seconds.get("localization", 0.0) + time.perf_counter() - t

    py_trees.trees.BehaviourTree.tick = timed_tick  # type: ignore[method-assign]
    split.wrap(robot, "connect", "start-up")
    split.wrap(robot, "activate", "start-up")
    operator = world.operator()
    split.wrap(operator, "place", "operator")
    collector = RealCollector(cfg, world.session, operator, out / "ds", seed, say=lambda line: None,
                              on_event=world.on_event)
    t0, r0 = time.perf_counter(), robot.clock.now()
    try:
        result = collector.run()
        wall, robot_s = time.perf_counter() - t0, robot.clock.now() - r0
    finally:
        world.session.close()
        py_trees.trees.BehaviourTree.tick = tick  # type: ignore[method-assign]
    # the operator's placement sleeps on the clock too (the object settling): the operator's, not the devices'
    devices = split.seconds.get("devices", 0.0)
    n = result.interactions
    localization = split.seconds.get("localization", 0.0)
    own = wall - devices - localization - split.seconds.get("operator", 0.0) - split.seconds.get("start-up", 0.0)
    agree = sum(a == b for a, b in zip(result.labels, world.truth, strict=False))
    return {"interactions": n, "wall_s": wall, "robot_s": robot_s, "devices_s": devices, "own_s": own,
            "drivers_s": split.seconds.get("drivers", 0.0), "localization_s": localization,
            "episodes": result.episodes, "arm_s": split.seconds.get("arm commands", 0.0),
            "operator_s": split.seconds.get("operator", 0.0), "startup_s": split.seconds.get("start-up", 0.0),
            "agree": agree, "labelled": min(len(world.truth), len(result.labels)), "fault": result.fault,
            "planned": sum(sh.interactions for sh in collector.plan)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--objects", nargs="+", default=["lego-brick", "jenga-block", "metal-cylinder"])
    ap.add_argument("--episodes", type=int, default=3, help="episodes per object (an initial grasp + 1 re-grasp)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--arm", help="another simulated arm type: sim_fetch (the Fetch's planner and pace)")
    ap.add_argument("--no-camera", action="store_true",
                    help="touch localization and the random grasp instead of the camera (config.robot.yaml's way)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="gws-bench-real-") as tmp:
        r = measure(args.objects, args.episodes, args.seed, Path(tmp), args.arm, camera=not args.no_camera)
    n = r["interactions"]
    if r["fault"]:
        print(f"the collection ended in a safe stop after {n} of {r['planned']} interactions: {r['fault']}")
    if n == 0:
        return
    print(f"{len(args.objects)} objects x {args.episodes} episodes: {n} grasp interactions (grasp, lift, label, "
          f"put down) through the emulators; start-up {r['startup_s']:.1f} s, operator {r['operator_s']:.1f} s")
    print(f"per interaction: robot time {r['robot_s'] / n:.2f} s (what the devices take on these timings), "
          f"wall {r['wall_s'] / n:.2f} s, of it devices (physics + emulators, camera) {r['devices_s'] / n:.2f} s, "
          f"gws's own {r['own_s'] / n:.3f} s, of which the drivers' requests to the emulators and their decoding "
          f"{r['drivers_s'] / n:.3f} s, the arm's commands (planning, for a planned arm) {r['arm_s'] / n:.3f} s")
    if r["localization_s"]:
        print(f"touch localization (the tree's ticks until Localize is done, per episode, apart from the grasps): "
              f"{r['localization_s'] / r['episodes']:.2f} s per episode")
    print(f"gws's own time per interaction / target {TARGET_OWN_S:.0f} s: ratio {r['own_s'] / n / TARGET_OWN_S:.3f} "
          f"({'met' if r['own_s'] / n <= TARGET_OWN_S else 'MISSED'}); it adds "
          f"{100 * r['own_s'] / r['robot_s']:.1f} % to the robot time")
    print(f"labels: the lift test agrees with the simulator's truth on {r['agree']} of {r['labelled']} grasps")


if __name__ == "__main__":
    main()
