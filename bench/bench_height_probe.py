"""Height by touch's descent on boxes of known height (``python bench/bench_height_probe.py``).

A 5 x 6 cm wooden box of each height in ``HEIGHTS`` stands on the box floor of the simulated robot (the
defaults of ``config.yaml``, seed 3); the gripper in the scan's probe posture runs one guarded descent
(:class:`gws.skills.height_probe.HeightProbe`, the scan's thresholds, 0.05 m/s) over a point of the box's top,
then one over the empty floor. Per box it prints the measured top less the box's height (mm), the sensor that
felt it, the fingertip force while the stop was confirmed, the false stops, and how far the box moved (mm;
simulator truth, for this bench only).
"""

from __future__ import annotations

import numpy as np

from gws.app.config import load_config
from gws.app.wiring import probe_geometry
from gws.hal.types import GraspPose
from gws.sim_backend.object_set import ObjectSpec
from gws.sim_backend.sim_robot import make_sim_robot
from gws.skills.height_probe import HeightProbe

HEIGHTS = (0.04, 0.08, 0.11, 0.13)
XY = (0.68, 0.02)


def wait(robot, done, steps: int = 300) -> None:  # noqa: ANN001
    for _ in range(steps):
        robot.clock.sleep(0.01)
        if done():
            return


def main() -> None:
    cfg = load_config()
    robot = make_sim_robot(cfg, seed=3)
    robot.connect()
    robot.activate()
    world, floor, probe = robot.extras["world"], cfg.workspace.table_height, probe_geometry()
    robot.gripper.set_mode(probe.mode)
    wait(robot, lambda: robot.gripper.status().ready and robot.gripper.status().mode is probe.mode)
    robot.gripper.go_to(probe.position)
    wait(robot, lambda: robot.gripper.status().ready and not robot.gripper.status().moving)
    print("box height | top - height | sensor | force | false stops | box moved")
    for h in (*HEIGHTS, None):
        robot.arm.teleport(GraspPose(0.70, 0.0, floor + 0.30, 0.0))
        world.remove_object()
        if h is not None:
            box = ObjectSpec(name="box", urdf=None, primitive={"shape": "box", "size": [0.05, 0.06, h]}, scale=1.0,
                             material="wood", mass=0.2)
            world.place_object(box, *XY, 0.3)
        robot.clock.sleep(0.3)
        before = world.object_pose()[0][:2].copy() if h is not None else None
        hp = HeightProbe(robot, *XY, hover=floor + cfg.workspace.max_object_height + 0.02,
                         bottom=floor + cfg.scan.probe_height, speed=0.05, probe=probe, settings=cfg.scan)
        while not hp.update():
            robot.clock.sleep(0.01)
        o = hp.outcome
        assert o is not None
        if h is None:
            print(f"none       | felt {o.felt}, stopped at {100 * (o.top - floor):.1f} cm above the floor")
            continue
        moved = float(np.hypot(*(world.object_pose()[0][:2] - before)))
        print(f"{100 * h:4.1f} cm    | {1000 * (o.top - floor - h):+.1f} mm      | {o.sensor:6} | {o.force:4.1f} N "
              f"| {o.false_stops}           | {1000 * moved:.2f} mm")
    robot.safe_stop()
    world.close()


if __name__ == "__main__":
    main()
