"""From configuration to running parts: the tree's parts, the robot, and a session of episodes.

A :class:`Session` is what ``gws-run`` drives: it owns the robot, gives each episode its scene (in
simulation: the next object of the set at a random pose) and the success judge, and closes everything
with a safe stop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from gws.app.config import Config, build_policy
from gws.app.tree import TreeParts
from gws.description.hand import (
    HAND_HALF_WIDTH,
    HAND_REAR,
    MIN_GRASP_PALM_HEIGHT,
    PROBE_DEPTH,
    PROBE_LEAD,
    PROBE_POSITION,
    PUSH_AXES,
    SENSOR_REACH,
    TOUCH_POINTS,
)
from gws.hal.builders import SECTIONS, BuildContext, WallClock, assemble_robot, is_simulated
from gws.hal.limits import off_walls
from gws.hal.robot import Robot, guard_attributes
from gws.hal.types import GraspPose, GripperMode
from gws.planners.measurement.disk import DiskModel, Sensor
from gws.planners.measurement.ellipse import EllipseModel
from gws.planners.measurement.occupancy import MeasurementModel
from gws.planners.particle_filter import ParticleFilter
from gws.skills.decisions import InitialGraspPolicy, refuse_truth, stability_threshold, truth_guarded
from gws.skills.lift_check import LiftCheck
from gws.skills.probe import ProbeGeometry


def episode_rng(seed: int, index: int) -> np.random.Generator:
    """The random stream of episode ``index`` of a run with ``seed``: object placement, policies and (in
    simulation) the sensor noise. Its own stream per episode, so episode i meets the same object at the
    same pose whatever the policies drew before it (runs of two pipelines compare episode by episode),
    and one episode can be re-run alone."""
    return np.random.default_rng([int(seed), int(index)])


def probe_geometry() -> ProbeGeometry:
    """Finger A is the probe: fingers vertical in basic mode, the palm yawed so that A leads the scan with
    the sensor shell on its back; B and C trail it, pads forward."""
    return ProbeGeometry(offset=(0.0, PROBE_LEAD, PROBE_DEPTH), lead=math.pi / 2, mode=GripperMode.BASIC,
                         position=PROBE_POSITION, rear=HAND_REAR, half_width=HAND_HALF_WIDTH,
                         touch_points=TOUCH_POINTS, push_axes=PUSH_AXES)


def scan_sensors() -> tuple[Sensor, ...]:
    """The sensors of the probe posture as the disk model sees them, relative to the probe tip (A): with
    the palm yawed so that its +y leads, a palm-frame point (x, y) is ``PROBE_LEAD - y`` behind the tip
    and ``-x`` to the left of the line. A's shell and the pads touch with about 1 cm."""
    return tuple(Sensor(back=PROBE_LEAD - y, side=-x, radius=SENSOR_REACH) for x, y in TOUCH_POINTS)


def pose_limits(cfg: Config):  # noqa: ANN201 - returns a clipping function
    """Clips a grasp pose into the box (palm centre inside the walls, the open fingers' footprint off them:
    :func:`~gws.hal.limits.off_walls`) and the safety height band, and never below the grasp floor
    (:data:`~gws.description.hand.MIN_GRASP_PALM_HEIGHT` above the table: lower, the closing fingertips stall
    on the box floor)."""
    z_lo = cfg.workspace.table_height + max(cfg.safety.min_palm_height, MIN_GRASP_PALM_HEIGHT)
    z_hi = cfg.workspace.table_height + cfg.safety.max_palm_height
    if z_hi < z_lo:
        raise ValueError(f"{cfg.source}: safety.max_palm_height = {cfg.safety.max_palm_height:g} m is below the grasp "
                         f"floor: allowed >= {MIN_GRASP_PALM_HEIGHT:g} m (description/hand.py MIN_GRASP_PALM_HEIGHT)")

    def clip(p: GraspPose) -> GraspPose:
        x, y = off_walls(p.x, p.y, p.theta, cfg.workspace)  # inside the walls by the open hand's footprint
        return GraspPose(x, y, float(np.clip(p.z, z_lo, z_hi)), p.theta)

    return clip


def filter_factory(cfg: Config):  # noqa: ANN201
    loc, ws = cfg.localization, cfg.workspace

    def make(rng: np.random.Generator) -> ParticleFilter:
        model: MeasurementModel | DiskModel
        geometric = dict(sensors=scan_sensors(), radius_range=(loc.radius_min, loc.radius_max),
                         radius_sigma=loc.radius_sigma, contact_sigma=loc.contact_sigma,
                         miss_weight=loc.miss_weight, stray_weight=loc.stray_weight,
                         push_weight=loc.push_weight, footprint=(HAND_REAR, HAND_HALF_WIDTH))
        if loc.model == "disk":
            model = DiskModel(**geometric)
        elif loc.model == "ellipse":
            model = EllipseModel(**geometric, aspect_range=(loc.aspect_min, 1.0), aspect_sigma=loc.aspect_sigma,
                                 yaw_sigma=loc.yaw_sigma)
        else:
            model = MeasurementModel(free_radius=loc.free_radius, contact_radius=loc.contact_radius,
                                     free_weight=loc.free_weight, contact_weight=loc.contact_weight,
                                     contact_offset=loc.contact_offset)
        return ParticleFilter(tuple(ws.center), tuple(ws.size), loc.n_particles, motion_sigma=loc.motion_sigma,
                              touched_sigma=loc.touched_sigma, push_distance=loc.push_distance,
                              model=model, rng=rng)

    return make


def initial_policy(cfg: Config) -> InitialGraspPolicy:
    """The initial-grasp policy ``policy.initial`` names."""
    return build_policy(cfg.policy.initial, cfg)


def tree_parts(cfg: Config) -> TreeParts:
    """Everything :func:`gws.app.tree.create_root` needs, from the configuration (no hardware)."""
    initial, encoder = initial_policy(cfg), build_policy(cfg.policy.encoder, cfg)
    stability, regrasp = build_policy(cfg.policy.stability, cfg), build_policy(cfg.policy.regrasp, cfg)
    return TreeParts(
        scan=cfg.scan, make_filter=filter_factory(cfg), box_center=tuple(cfg.workspace.center),
        box_size=tuple(cfg.workspace.size), floor_z=cfg.workspace.table_height, probe=probe_geometry(),
        grasp=cfg.grasp, initial_policy=initial, encoder=encoder, stability=stability, regrasp=regrasp,
        limits=pose_limits(cfg), p_threshold=stability_threshold(cfg.policy.p_threshold, stability),
        max_trials=cfg.policy.max_trials, scan_timeout_s=cfg.run.scan_timeout_s,
        grasp_timeout_s=cfg.run.grasp_timeout_s, verify_s=cfg.run.verify_s)


# --- sessions -------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Truth:
    """What is known of an episode's scene: in simulation everything, on the robot only a name."""

    name: str = ""
    group: str = ""
    material: str = ""
    set_name: str = ""
    xy: tuple[float, float] | None = None
    pose: tuple[float, float, float, float] | None = None


class Session:
    """Base: a robot, a success judge, per-episode scenes, and a safe close."""

    seed: int = 0

    def __init__(self, robot: Robot, lift_check: LiftCheck | None = None) -> None:
        self.robot = robot
        self.on_event = None
        self.lift_check = lift_check or LiftCheck()

    def start(self) -> None:
        self.robot.connect()
        self.robot.activate()

    def begin_episode(self, index: int, rng: np.random.Generator,
                      placement: tuple[float, float, float] | None = None) -> Truth:
        """The episode's scene; ``placement`` (x, y, yaw of the object) only where the backend can place it."""
        if placement is not None:
            raise ValueError("the object's placement can be set in simulation only")
        return Truth()

    def object_xy(self) -> tuple[float, float] | None:
        """Where the object is now, if the backend knows (the simulator does; the robot does not)."""
        return None

    def judge(self) -> bool:
        """On the robot: the observable lift test (:meth:`gws.skills.lift_check.LiftCheck.held_now`, with the
        thresholds of ``policy.stability`` when that is the lift test, else the calibrated defaults) on the
        gripper status now and the latest fingertip samples: those read since the last read, or the newest
        one when the grasp's own recording has just read them all. A label: it refuses inside a decision."""
        refuse_truth("the success judge")
        status = self.robot.gripper.status()
        samples = self.robot.sensors.read() or [self.robot.sensors.latest()]
        return self.lift_check.held_now(status, samples)

    def close(self) -> list[str]:
        """The safe stop, then whatever the device builders started (emulators, worlds) is closed."""
        problems = self.robot.safe_stop()
        return problems + self.robot.close()


WORLD_TRUTH = {
    "client": "the pybullet client (world.client)",
    "object_pose": "the world's object pose (world.object_pose)",
    "object_lifted": "the world's lift test (world.object_lifted)",
    "_object": "the world's object slot (world.object: body, rest height, height)",
}
"""The simulated world's truth channels, closed to decisions (:func:`gws.hal.robot.guard_attributes`): while
a decision runs each is a :class:`~gws.hal.robot.Gate` that only the simulated devices (``gws.sim_backend``,
which implement the HAL the decision may read) pass; itself again after it."""


class SimSession(Session):
    """The simulated robot; episode i grasps object i mod n of the set at a random pose and yaw."""

    SETTLE_S = 0.3

    def __init__(self, cfg: Config, *, gui: bool, seed: int, objects: str | None) -> None:
        from gws.sim_backend.object_set import load_object_set
        from gws.sim_backend.sim_robot import make_sim_robot

        self.object_set = load_object_set(objects or cfg.sim.objects)
        super().__init__(make_sim_robot(cfg, gui=gui, seed=seed))
        self.cfg, self.seed = cfg, seed
        self.world = self.robot.extras["world"]
        self._truth = truth_guarded(self._lifted)
        guard_attributes(self.world, WORLD_TRUTH, trusted=("gws.sim_backend.",))

    def _clear_the_box(self) -> None:
        """The hand up out of the way (as high as the safety band allows) before the next object appears."""
        arm = self.robot.arm
        if arm.is_active:
            home = arm.pose()
            top = self.cfg.workspace.table_height + self.cfg.safety.max_palm_height - 0.01
            cx, cy = self.cfg.workspace.center
            arm.teleport(GraspPose(float(cx), float(cy), top, home.theta))

    def begin_episode(self, index: int, rng: np.random.Generator,
                      placement: tuple[float, float, float] | None = None) -> Truth:
        """Object ``index`` mod n of the set at a random pose, or at ``placement`` (x, y, yaw)."""
        spec = self.object_set.objects[index % len(self.object_set.objects)]
        self.world.remove_object()
        self._clear_the_box()
        if placement is None:
            placed = self.world.place_object_randomly(spec, rng)
        else:
            placed = self.world.place_object(spec, *placement)
        # the noise of this episode's sensors and of the arm's effort estimate comes from the episode's stream
        # too (the simulated Fetch keeps its estimator on the trajectory executor behind the planner)
        arm = self.robot.arm
        for device in (self.robot.sensors, getattr(arm, "executor", arm)):
            reseed = getattr(device, "reseed", None)
            if reseed is not None:
                reseed(np.random.default_rng(rng.integers(2**63)))
        self.robot.clock.sleep(self.SETTLE_S)
        pos, orn = self.world.object_pose()
        yaw_now = float(self.world.client.getEulerFromQuaternion(orn)[2])
        return Truth(name=spec.name, group=str(getattr(spec, "set", "") or ""), material=spec.material,
                     set_name=self.object_set.name, xy=(float(pos[0]), float(pos[1])),
                     pose=(float(pos[0]), float(pos[1]), float(pos[2]), yaw_now)) if placed else Truth()

    def object_xy(self) -> tuple[float, float] | None:
        """Where the object is now: the evaluation's localization error, and the oracle condition's
        estimate (handed to the ``Oracle location`` leaf alone). It raises
        :class:`~gws.skills.decisions.TruthLeak` when a decision calls it."""
        refuse_truth("object_xy (the world's object position)")
        pose = self.world.object_pose()
        return None if pose is None else (float(pose[0][0]), float(pose[0][1]))

    def judge(self) -> bool:
        """The simulator's truth (object high enough, touching the hand only): labels and evaluation. It
        raises :class:`~gws.skills.decisions.TruthLeak` when a decision calls it."""
        return self._truth()

    def _lifted(self) -> bool:
        return bool(self.world.object_lifted(self.cfg.grasp.success_height))



def watch_truth(session: Any) -> Any:
    """A :class:`~gws.sim_backend.truth_monitor.TruthMonitor` on a simulated session's world and arm (imported
    here: on the robot, where no truth is known, the simulator is never loaded; None there). The labeller's:
    hand it to no decision; ``close()`` it with the session's episode."""
    world = getattr(session, "world", None)
    if world is None or not hasattr(world, "add_post_step"):
        return None
    from gws.sim_backend.truth_monitor import TruthMonitor

    return TruthMonitor(world, session.robot.arm)


def truth_fields(monitor: Any, record: Any) -> dict[str, Any]:
    """The :class:`~gws.data.records.InteractionEntry` truth fields of ``record`` (ask in the records'
    order); empty (unknown) without a monitor."""
    return {} if monitor is None else monitor.interaction_truth(record)


def planned_arm(executor: Any, options: Any, *, seed: int) -> Any:
    """``BuildContext.plan_arm`` of the real robot: the motion planner in front of a Fetch's trajectory executor
    (:class:`gws.planners.planned_arm.PlannedArm`), imported when a Fetch is built: its collision checker loads
    pybullet, which a robot with another arm never needs."""
    from gws.planners.planned_arm import PlannedArm

    return PlannedArm(executor, options, seed=seed)


def open_session(cfg: Config, *, sim: bool, gui: bool = False, seed: int = 0,
                 objects: str | None = None) -> Session:
    """The simulated robot with ``sim``; otherwise the real devices named in the config, on the wall clock."""
    if sim:
        return SimSession(cfg, gui=gui, seed=seed, objects=objects)
    simulated = [f"{k}.type={getattr(cfg, k).type}" for k in SECTIONS if is_simulated(getattr(cfg, k).type)]
    if simulated:
        raise ValueError(f"{cfg.source}: gws-run without --sim needs real device types, but "
                         f"{', '.join(simulated)} name simulated devices; add --sim to run in simulation")
    ctx = BuildContext(config=cfg, clock=WallClock(), rng=np.random.default_rng(seed), plan_arm=planned_arm)
    stability = cfg.policy.stability
    check = stability.check() if getattr(stability, "type", "") == "lift_test" else None
    return Session(assemble_robot(cfg, ctx), check)
