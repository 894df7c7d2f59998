"""Wiring of the simulated robot: one world, the gripper body, and the four HAL devices over it."""

from __future__ import annotations

import importlib
import logging
from typing import Any

import numpy as np

from gws.app.config import Config, SimGripperConfig, SimSensorsConfig, SimWristArmConfig
from gws.hal.robot import Robot
from gws.hal.types import GraspPose
from gws.sim_backend.clock import SimClock
from gws.sim_backend.gripper import SimGripper
from gws.sim_backend.gripper_model import FINGER_REACH, PALM_HALF_HEIGHT, load_gripper
from gws.sim_backend.tactile import SimTactileSensors
from gws.sim_backend.world import SimWorld
from gws.sim_backend.wrist import TRANSIT_CLEARANCE, SimWristArm

log = logging.getLogger(__name__)


def home_pose(world: SimWorld) -> GraspPose:
    """Where the gripper starts: over the box centre, fingertips clear of the walls."""
    cx, cy = world.workspace.center
    z = world.wall_top_z + FINGER_REACH + TRANSIT_CLEARANCE
    return GraspPose(float(cx), float(cy), z, 0.0)


def _section(value: Any, cls: type) -> Any:
    return value if isinstance(value, cls) else cls()


def make_sim_robot(config: Config, *, gui: bool = False, seed: int = 0) -> Robot:
    """A :class:`~gws.hal.robot.Robot` on a fresh :class:`SimWorld`: wrist arm, 3F gripper, fingertip
    sensors, the simulated clock and, when ``gws.sim_backend.camera`` is available, the camera.

    The devices are created but not connected (``robot.connect(); robot.activate()`` as for the real
    robot). ``robot.extras["world"]`` is the world (close it when done; ``robot.extras["close"]()``
    does the same)."""
    world = SimWorld(config.physics, config.workspace, gui=gui or bool(config.sim.gui))
    home = home_pose(world)
    body = load_gripper(world.client, (home.x, home.y, home.z + PALM_HALF_HEIGHT))
    world.gripper_body = body.body_id
    rng = np.random.default_rng(seed)
    arm = SimWristArm(world, body, _section(config.arm, SimWristArmConfig), config.safety)
    gripper = SimGripper(world, body, _section(config.gripper, SimGripperConfig), config.safety)
    sensors = SimTactileSensors(world, body, _section(config.sensors, SimSensorsConfig),
                                rng=np.random.default_rng(rng.integers(2**63)))
    clock = SimClock(world)
    camera = None
    try:
        cam_mod = importlib.import_module("gws.sim_backend.camera")
    except ImportError:
        cam_mod = None
    if cam_mod is not None and hasattr(cam_mod, "SimCamera"):
        try:
            camera = cam_mod.SimCamera(world.client, config.camera, clock=clock)
        except TypeError:  # an older SimCamera without the clock argument
            camera = cam_mod.SimCamera(world.client, config.camera)
    else:
        log.debug("gws.sim_backend.camera is not available: the simulated robot has no camera")
    robot = Robot(arm=arm, gripper=gripper, sensors=sensors, clock=clock, camera=camera)
    robot.extras.update(world=world, gripper_body=body, close=world.close, seed=seed)
    return robot
