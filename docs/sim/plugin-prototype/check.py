"""Loads the prototype plugin into a simulated robot's pybullet client, runs one random grasp per test object
and compares the plugin's raw pad forces with ``SimTactileSensors._raw`` at every physics step (bit for
bit), and the time each takes. See README.md here for how to build the plugin; run from the project root:
``python docs/sim/plugin-prototype/check.py /tmp/gws_pads.so``."""

import ctypes
import sys
import time

import numpy as np

from gws.app.config import load_config
from gws.app.sim_cli import GraspBench
from gws.sim_backend.object_set import load_object_set


class GwsPads(ctypes.Structure):
    _fields_ = [("enabled", ctypes.c_int), ("body", ctypes.c_int), ("pads", ctypes.c_int * 3),
                ("steps", ctypes.c_long), ("raw", ctypes.c_double * 9), ("ns", ctypes.c_long)]


def main(path: str) -> None:
    bench = GraspBench(load_config([]), seed=0)
    world, robot = bench.world, bench.robot
    plugin = world.client.loadPlugin(path, "_gws")
    state = GwsPads.in_dll(ctypes.CDLL(path), "gws_pads_state")  # the plugin's own copy: the same library
    world.client.executePluginCommand(plugin, "", [robot.gripper.body.body_id, *robot.gripper.body.pad_links], [])
    raw = np.ctypeslib.as_array(state.raw)
    ticks, equal, touching, python_s = 0, 0, 0, 0.0

    def compare() -> None:
        nonlocal ticks, equal, touching, python_s
        world.invalidate_contacts()  # the Python side reads this step afresh, query included
        t = time.perf_counter()
        mine = robot.sensors._raw()
        python_s += time.perf_counter() - t
        ticks += 1
        equal += mine == raw.tolist()
        touching += any(mine)

    world.add_post_step(compare)
    for i, spec in enumerate(load_object_set("test").objects):
        bench.run_object(spec, 1, 0, np.random.default_rng([2, i]))
    print(f"{ticks} steps ({touching} with a pad pushed): the plugin's raw forces equal Python's at {equal}")
    print(f"per step: the plugin {state.ns / 1e3 / ticks:.2f} us, the Python (its contact query included) "
          f"{1e6 * python_s / ticks:.2f} us")


if __name__ == "__main__":
    main(sys.argv[1])
