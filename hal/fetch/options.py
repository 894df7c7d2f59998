"""The options of the Fetch arm types: :class:`FetchArmOptions`, the planning keys that the simulated
(``arm: {type: sim_fetch}``, :mod:`gws.sim_backend.fetch_arm`) and the real Fetch share, and
:class:`FetchRosbridgeConfig` (``arm: {type: fetch_rosbridge}``), beside its builder in
:mod:`gws.hal.fetch.rosbridge`.

Both builders make a trajectory executor and put the motion planner in front of it with
:func:`plan_arm` (the planners sit above the HAL: whoever assembles the robot hands the planner in).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

from gws.config import spec
from gws.hal.builders import BuildContext


@dataclass(frozen=True)
class FetchArmOptions:
    """How a Fetch arm plans and times its motions, and where the robot stands: the keys both Fetch types
    share. A type redeclares a key where its default, range or doc differs."""

    planner: str = spec("rrtconnect", choices=("rrtconnect", "est"), doc="OMPL RRTConnect, or our EST (the paper's)")
    planning_time: float = spec(1.0, lo=0.01, hi=60.0, doc="s per planning attempt")
    planning_attempts: int = spec(3, lo=1, hi=20, doc="attempts before the motion counts as impossible")
    velocity_scaling: float = spec(1.0, lo=0.01, hi=1.0, doc="fraction of the joint velocity limits")
    acceleration_scaling: float = spec(1.0, lo=0.01, hi=1.0, doc="fraction of the joint acceleration limits")
    collision_padding: float = spec(0.01, lo=0.0, hi=0.1, doc="m the planner adds to the table and walls")
    torso_height: float = spec(0.38, lo=0.0, hi=0.38615, doc="m of torso lift, fixed while the arm moves")
    base_position: list[float] = spec([0.08, 0.0], length=2, doc="x, y of base_link in the world")
    base_yaw: float = spec(0.0, lo=-3.1416, hi=3.1416, doc="rad")
    table_edge: float = spec(0.35, lo=-2.0, hi=2.0, doc="x of the table's near edge: nearer, no table")
    speed: float = spec(0.25, lo=0.001, hi=2.0, doc="default Cartesian speed, m/s")
    transit_height: float = spec(0.12, lo=0.02, hi=0.5, doc="m above the table for moves over the walls")


@dataclass(frozen=True)
class FetchRosbridgeConfig(FetchArmOptions):
    """The real Fetch arm through rosbridge: trajectories planned here, executed by the robot's
    FollowJointTrajectory controller; joint states from /joint_states."""

    BACKEND: ClassVar[str] = "gws.hal.fetch.rosbridge:build"
    type: str = "fetch_rosbridge"
    host: str = spec("localhost", doc="the robot (rosbridge_websocket) host name or address")
    port: int = spec(9090, lo=1, hi=65535)
    controller: str = spec("arm_controller", choices=("arm_controller", "arm_with_torso_controller"),
                           doc="its follow_joint_trajectory action gets the goals")
    connect_timeout: float = spec(5.0, lo=0.1, hi=120.0, doc="s to open the websocket and see joint states")
    server_timeout: float = spec(3.0, lo=0.1, hi=120.0, doc="s to hear the action server's status")
    state_timeout: float = spec(0.5, lo=0.01, hi=10.0, doc="s: older joint states count as lost")
    goal_slack: float = spec(2.0, lo=0.0, hi=60.0, doc="s past a trajectory's end before its goal counts as lost")
    min_force_limit: float = spec(15.0, lo=0.0, hi=500.0, doc="N, floor of guarded-move limits (effort noise)")
    dry_run: bool = spec(False, doc="plan and log trajectories, send nothing (the arm stays still)")
    # the real arm: slower, more padding, a higher transit, the robot's frame named
    velocity_scaling: float = spec(0.3, lo=0.01, hi=1.0, doc="fraction of the joint velocity limits")
    acceleration_scaling: float = spec(0.3, lo=0.01, hi=1.0, doc="fraction of the joint acceleration limits")
    collision_padding: float = spec(0.02, lo=0.0, hi=0.1, doc="m the planner adds to the table and walls")
    torso_height: float = spec(0.38, lo=0.0, hi=0.38615, doc="m; raised there at activation")
    base_position: list[float] = spec([0.08, 0.0], length=2, doc="x, y of base_link in the world frame")
    table_edge: float = spec(0.35, lo=-2.0, hi=2.0, doc="x of the table's near edge (world frame)")
    speed: float = spec(0.25, lo=0.001, hi=1.0, doc="default Cartesian speed, m/s (move_to's straight parts)")
    transit_height: float = spec(0.25, lo=0.02, hi=0.6, doc="m above the table for moves over the walls")


def plan_arm(ctx: BuildContext, executor: Any, options: FetchArmOptions) -> Any:
    """What a Fetch builder returns: ``ctx.plan_arm`` (the motion planner, handed in by whoever assembles
    the robot) put in front of ``executor``, planning with ``options`` and a seed drawn from ``ctx.rng``;
    its ``close`` (the executor's link and the planner's collision world) joins ``ctx.closers``."""
    if ctx.plan_arm is None:
        raise ValueError(f"arm.type={getattr(options, 'type', '?')} needs a motion planner in front of it, and "
                         "the BuildContext has none (BuildContext.plan_arm: set by whoever assembles the robot)")
    arm = ctx.plan_arm(executor, options, seed=int(ctx.rng.integers(2**31 - 1)))
    ctx.closers.append(arm.close)
    return arm
