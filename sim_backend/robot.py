"""Wiring of the simulated robot: one world, the gripper body, and the four HAL devices over it."""

from __future__ import annotations

import logging

import numpy as np

from gws.app.config import Config, SimCameraConfig, SimGripperConfig, SimSensorsConfig, SimWristArmConfig
from gws.hal.builders import BuildContext, build_devices
from gws.hal.limits import TRANSIT_CLEARANCE
from gws.hal.robot import Robot
from gws.hal.types import GraspPose
from gws.sim_backend.camera import SimCamera
from gws.sim_backend.clock import SimClock
from gws.sim_backend.gripper import SimGripper
from gws.sim_backend.gripper_model import FINGER_REACH, PALM_HALF_HEIGHT, load_gripper
from gws.sim_backend.tactile import SimTactileSensors
from gws.sim_backend.world import SimWorld
from gws.sim_backend.wrist import SimWristArm

log = logging.getLogger(__name__)


def home_pose(world: SimWorld) -> GraspPose:
    """Where the gripper starts: over the box centre, fingertips clear of the walls."""
    cx, cy = world.workspace.center
    z = world.wall_top_z + FINGER_REACH + TRANSIT_CLEARANCE
    return GraspPose(float(cx), float(cy), z, 0.0)


def build_wrist(options: SimWristArmConfig, ctx: BuildContext) -> SimWristArm:
    return SimWristArm(ctx.need_world("arm", options), ctx.gripper_body, options, ctx.config.safety)


def build_gripper(options: SimGripperConfig, ctx: BuildContext) -> SimGripper:
    return SimGripper(ctx.need_world("gripper", options), ctx.gripper_body, options, ctx.config.safety)


def build_sensors(options: SimSensorsConfig, ctx: BuildContext) -> SimTactileSensors:
    world = ctx.need_world("sensors", options)
    return SimTactileSensors(world, ctx.gripper_body, options, rng=np.random.default_rng(ctx.rng.integers(2**63)))


def build_camera(options: SimCameraConfig, ctx: BuildContext) -> SimCamera:
    world = ctx.need_world("camera", options)
    return SimCamera(world.client, options, clock=ctx.clock)


def make_sim_robot(config: Config, *, gui: bool = False, seed: int = 0) -> Robot:
    """A :class:`~gws.hal.robot.Robot` on a fresh :class:`SimWorld`, each device built by the builder its
    config type names (:mod:`gws.hal.builders`): by default the wrist arm, the 3F gripper, the fingertip
    sensors and the camera, on the simulated clock. A ``sim_*`` type may instead put a real driver in
    front of an emulator of the device that is backed by this world.

    The devices are created but not connected (``robot.connect(); robot.activate()`` as for the real
    robot). ``robot.extras["world"]`` is the world; ``robot.close()`` (after the safe stop) stops what
    the builders started and closes the world."""
    world = SimWorld(config.physics, config.workspace, gui=gui or bool(config.sim.gui))
    home = home_pose(world)
    body = load_gripper(world.client, (home.x, home.y, home.z + PALM_HALF_HEIGHT))
    world.gripper_body = body.body_id
    clock = SimClock(world)
    ctx = BuildContext(config=config, clock=clock, rng=np.random.default_rng(seed), world=world,
                       gripper_body=body)
    try:
        parts = build_devices(config, ctx)
    except BaseException:
        for closer in reversed(ctx.closers):
            closer()
        world.close()
        raise
    robot = Robot(arm=parts["arm"], gripper=parts["gripper"], sensors=parts["sensors"], clock=clock,
                  camera=parts["camera"], closers=[*ctx.closers, world.close])
    robot.extras.update(world=world, gripper_body=body, close=robot.close, seed=seed)
    return robot
