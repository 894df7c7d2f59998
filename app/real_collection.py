"""Collecting the visio-haptic dataset on the devices: the paper's protocol on a lab's own robot
(``gws-collect --config config.robot.yaml --out DIR [--objects FILE]``; docs/devices.md#collecting-on-your-robot).

The plan is the simulated collection's (:func:`gws.data.plan.make_plan`: Set 1 and Set 2, their numbers of
initial grasps and re-grasps, every episode's seed, shards of ``collect.shard_episodes`` episodes), over the
objects of the lab's object file (``--objects``: YAML with ``objects: [{name:, material:}, ...]``, the shape
of a shipped object set, whose other keys are ignored; default: the sets the config names). Per object the
operator is asked, in one line naming it, to put it in the box (:mod:`gws.app.operator`); then each episode:

1. the initial grasp, by the tree's own leaves: from the camera's depth image when the robot has a camera
   (the collection's vision policy, with its noise and exploration: ``collect.vision_*``), else touch
   localization (Scan, Localize) and the random grasp around the estimate (``policy.initial``);
2. the lift and hold (the tree's LiftTest leaf), labelled by the observable lift test
   (:class:`~gws.skills.lift_check.LiftCheck`, the session's judge: finger positions and fingertip forces,
   never anything else);
3. each re-grasp as the protocol says (the tree's Adjust leaf with the random re-grasp: put down where it
   was grasped, g <- g + delta uniform within the re-grasp ranges, grasp, lift, label);
4. after the episode's last grasp, a held object is carried to a random pose inside the box and put down
   (``collect.put_away: place``) or let fall from the lift height there (``drop``, as the paper's
   collection did); a grasp that did not hold has let it fall where it was.

The episode's tree has the tree's fault guard and SafeStop: any device fault (or Ctrl-C) is the tree's safe
stop (arm stopped, gripper opened), the collection ends, and what was collected is kept. After every episode
its shard file is rewritten whole (temporary file, then rename) with the episodes so far, so a kill or a
fault loses at most the episode in progress; the same command later (another day) checks the folder
against the plan and goes on with the next planned episode. A folder of another plan or robot is refused
in one line. ``p`` pauses at the next safe point: between two episodes, the hand open and clear.

Nothing here imports the simulator: the emulated rehearsal (:mod:`gws.app.emulated_collection`) runs this
same code on the real drivers against the device emulators, with the simulator as the physical world.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import py_trees
import yaml
from py_trees.common import Status

import gws
from gws.app.config import Config
from gws.app.interrupts import DriverBoard, Interrupt
from gws.app.operator import ObjectToPlace, Operator, OperatorQuit
from gws.app.wiring import Session, filter_factory, initial_policy, pose_limits, probe_geometry
from gws.behaviors.base import HardwareBehaviour, close_blackboard_to_decisions
from gws.behaviors.grasp import Adjust, InitialGrasp, LiftTest
from gws.behaviors.safety import SafeStop, StageTimeout, fault_guard
from gws.behaviors.scan import Localize, ScanWorkspace
from gws.config.atomic import replacing
from gws.data.plan import (
    DATASET_FORMAT,
    EVENTS,
    CollectError,
    ShardPlan,
    make_plan,
    plan_digest,
    prepare_folder,
)
from gws.data.records import EpisodeEntry, InteractionEntry, RecordError, open_record, write_episodes
from gws.hal.builders import SECTIONS
from gws.hal.errors import HalError, MotionError
from gws.hal.robot import deciding
from gws.hal.types import MATERIAL_CLASSES, GraspPose, mode_index
from gws.planners.policies import RandomRegrasp
from gws.planners.vision import VisionGraspPolicy, VisionInitialPolicy, segment_object
from gws.skills.interaction import GraspConfig, GraspRecord
from gws.skills.lift_check import LiftCheck
from gws.skills.release import Release

log = logging.getLogger("gws.collect")

SHIPPED_SETS = Path(gws.__file__).resolve().parent / "sim_backend" / "object_sets"
"""Where the shipped object files lie (read as YAML here, nothing of the simulator imported)."""
PUT_AWAY_DRAWS = 20
"""Random put-away poses drawn while the arm refuses them; then the object is put down where it is."""
TURN_AFTER = 10
"""Vision draws refused by the arm before the fingers close across the object's major axis instead."""


# --- the lab's objects -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class LabObject:
    name: str
    material: str


def object_file(objects: str) -> Path:
    """The file ``objects`` names: a path, or a shipped set's name (``train``, ``train.yaml``)."""
    path = Path(objects).expanduser()
    if path.is_file():
        return path.resolve()
    for candidate in (SHIPPED_SETS / objects, SHIPPED_SETS / f"{objects}.yaml"):
        if candidate.is_file():
            return candidate
    raise CollectError(f"--objects {objects}: no such file (nor a shipped set: "
                       f"{', '.join(sorted(p.stem for p in SHIPPED_SETS.glob('*.yaml')))})")


def read_objects(objects: str) -> list[LabObject]:
    """The objects of an object file: ``objects:`` a list of mappings with a unique ``name`` and a ``material``
    of :data:`~gws.hal.types.MATERIAL_CLASSES`; :class:`CollectError` naming the file, the entry and the key."""
    path = object_file(objects)
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as e:
        raise CollectError(f"{path}: not a readable YAML object file ({e})") from None
    items = data.get("objects") if isinstance(data, dict) else None
    if not isinstance(items, list) or not items:
        raise CollectError(f"{path}: objects: expected a non-empty list of {{name: ..., material: ...}}")
    out: list[LabObject] = []
    for i, item in enumerate(items):
        name = item.get("name") if isinstance(item, dict) else None
        material = item.get("material") if isinstance(item, dict) else None
        if not isinstance(name, str) or not name.strip():
            raise CollectError(f"{path}: objects[{i}].name = {name!r}: expected the object's name")
        if material not in MATERIAL_CLASSES:
            raise CollectError(f"{path}: objects[{i}].material = {material!r} ({name}): expected one of "
                               f"{', '.join(MATERIAL_CLASSES)}")
        if any(o.name == name for o in out):
            raise CollectError(f"{path}: objects[{i}].name = {name!r}: named twice")
        out.append(LabObject(name, material))
    return out


def with_objects(cfg: Config, objects: str | None) -> Config:
    """``cfg`` with both collection sets on ``objects`` (``--objects``), resolved to its file."""
    if objects is None:
        return cfg
    path = str(object_file(objects))
    c = cfg.collect
    return cfg.with_overrides(collect=dataclasses.replace(
        c, set1=dataclasses.replace(c.set1, objects=path), set2=dataclasses.replace(c.set2, objects=path)))


def real_plan(cfg: Config, seed: int) -> list[ShardPlan]:
    """The collection's plan over the object files the config's sets name (:func:`gws.data.plan.make_plan`)."""
    return make_plan(cfg, seed, names_of=lambda objects: [o.name for o in read_objects(objects)])


def robot_line(cfg: Config) -> str:
    """The robot a collection is made on, in one line: each device's type and where it is reached."""
    parts = []
    for section in SECTIONS:
        options = getattr(cfg, section)
        where = [str(getattr(options, k)) for k in ("host", "port", "ports", "serial", "link", "layout")
                 if getattr(options, k, None) not in (None, "", [])]
        parts.append(f"{section} {options.type}" + (f" ({', '.join(where)})" if where else ""))
    return "; ".join(parts)


# --- the episode's tree -------------------------------------------------------------------------------------
class PutAway(HardwareBehaviour):
    """After an episode's last grasp: a held object (by the observable lift test on the grasp's record) is
    carried to a random pose inside the box (x, y uniform over the box, yaw turned by up to +-90 degrees,
    kept off the walls by ``limits``) and put down there (``how="place"``: lowered to its grasp height and
    let go) or let fall from the lift height (``"drop"``). A grasp that did not hold opens where it is.
    Then the hand goes to ``clear`` when given (with a camera: above the box's edge away from the camera,
    out of its view of the box, as the simulated collection clears the box before each placement).

    Blackboard: reads record, grasp, holding, lifted; writes holding."""

    def __init__(self, grasp_cfg: GraspConfig, limits: Callable[[GraspPose], GraspPose], center: tuple[float, float],
                 size: tuple[float, float], how: str, check: LiftCheck, clear: GraspPose | None = None,
                 name: str = "PutAway") -> None:
        super().__init__(name)
        self.cfg, self.limits, self.center, self.size = grasp_cfg, limits, center, size
        self.how, self.check, self.clear = how, check, clear
        self.clearing = False
        self.keys(read=("record", "grasp", "holding", "lifted"), write=("holding",))
        self.rng: np.random.Generator | None = None
        self.release: Release | None = None
        self.target: GraspPose | None = None

    def setup(self, **kwargs: Any) -> None:
        super().setup(**kwargs)
        self.rng = kwargs.get("rng")
        if self.rng is None:
            raise KeyError(f"{self.name}: setup() needs rng=")

    def initialise(self) -> None:
        self.release, self.target, self.clearing = None, None, False

    def held(self, record: GraspRecord | None) -> bool:
        """Whether the observable lift test says the lifted grasp ``record`` (without its label) still holds."""
        return bool(record is not None and record.lifted and self.check.held_in_record(record))

    def draw(self, grasp: GraspPose) -> GraspPose:
        """A random put-away pose of the palm, at the height and about the yaw of ``grasp`` (the held one)."""
        assert self.rng is not None
        (cx, cy), (sx, sy) = self.center, self.size
        x, y = cx + self.rng.uniform(-sx / 2, sx / 2), cy + self.rng.uniform(-sy / 2, sy / 2)
        theta = math.remainder(grasp.theta + self.rng.uniform(-math.pi / 2, math.pi / 2), 2 * math.pi)
        return self.limits(GraspPose(float(x), float(y), grasp.z, float(theta)))

    def step(self) -> Status:
        assert self.robot is not None
        robot, g = self.robot, self.cfg
        if self.release is None and self.target is None:
            record: GraspRecord | None = self.get("record") if self.get("holding", False) else None
            observed = None if record is None else record.observed()  # the label is the labeller's alone
            with deciding(self.name):  # where to put the object: from what the robot observes alone
                held = self.held(observed)
            if not held:
                self.release = Release.drop(robot, robot.arm.pose().z, g.close_force)
                self.feedback_message = "letting go (nothing held)"
            else:
                lift_z, grasp = robot.arm.pose().z, self.get("grasp")
                for _ in range(PUT_AWAY_DRAWS):
                    with deciding(self.name):
                        target = self.draw(grasp)
                    try:
                        robot.arm.move_to(GraspPose(target.x, target.y, lift_z, target.theta))
                    except MotionError:
                        continue
                    self.target = target
                    self.feedback_message = (f"carrying to ({target.x:.3f}, {target.y:.3f}, "
                                             f"{math.degrees(target.theta):.0f}°)")
                    break
                else:  # no reachable pose: put it down where it is
                    self.target = self.get("grasp")
            return Status.RUNNING
        if self.release is None:
            if robot.arm.is_moving():
                return Status.RUNNING
            assert self.target is not None
            self.release = (Release.put_down(robot, self.target, g.close_force, g.approach_height, g.close_s)
                            if self.how == "place" else Release.drop(robot, robot.arm.pose().z, g.close_force))
        if not self.clearing:
            if not self.release.update():
                return Status.RUNNING
            self.bb.holding = False
            self.clearing = True
            if self.clear is not None:  # out of the camera's view of the box, for the next vision grasp
                try:
                    robot.arm.move_to(self.clear)
                except MotionError:
                    pass  # where it is, then: the next vision grasp sees what it sees
            return Status.RUNNING
        return Status.RUNNING if robot.arm.is_moving() else Status.SUCCESS


@dataclass
class CollectionParts:
    """What every episode's tree is built from (no hardware): the config's parts, built once."""

    cfg: Config
    camera: bool
    camera_xy: tuple[float, float] | None = None
    """Where the camera is (x, y in the base frame, from its frame's pose): the hand clears its view."""

    def clear_pose(self) -> GraspPose | None:
        """Above the middle of the box's edge farthest from the camera, as high as the safety band allows less
        1 cm, the palm along that edge: the head camera sees the box past it (None without a camera)."""
        if self.camera_xy is None:
            return None
        ws = self.cfg.workspace
        (cx, cy), (sx, sy) = ws.center, ws.size
        u = np.array([cx - self.camera_xy[0], cy - self.camera_xy[1]])
        if np.linalg.norm(u) < 1e-6:
            return None
        if abs(u[0]) * sy >= abs(u[1]) * sx:  # the far edge is an x edge (the camera in front or behind)
            x, y, theta = cx + np.sign(u[0]) * sx / 2, cy, math.pi / 2
        else:
            x, y, theta = cx, cy + np.sign(u[1]) * sy / 2, 0.0
        top = ws.table_height + self.cfg.safety.max_palm_height - 0.01
        return pose_limits(self.cfg)(GraspPose(float(x), float(y), top, theta))

    def __post_init__(self) -> None:
        cfg, c, ws = self.cfg, self.cfg.collect, self.cfg.workspace
        clip = pose_limits(cfg)
        top = ws.table_height + cfg.safety.max_palm_height - cfg.grasp.lift_height

        def limits(pose: GraspPose) -> GraspPose:  # the box, the grasp floor, and room above for the lift
            p = clip(pose)
            return GraspPose(p.x, p.y, min(p.z, max(top, clip(GraspPose(p.x, p.y, -np.inf, p.theta)).z)), p.theta)

        self.limits = limits
        stability = cfg.policy.stability
        self.check = stability.check() if getattr(stability, "type", "") == "lift_test" else LiftCheck()
        if self.camera:  # the collection's vision policy: the paper's protocol (noise, exploration)
            grasp = VisionGraspPolicy(ws.table_height, xy_sigma=c.vision_xy_sigma, theta_sigma=c.vision_theta_sigma,
                                      z_sigma=c.vision_z_sigma, explore=c.vision_explore,
                                      z_limits=(ws.table_height + cfg.safety.min_palm_height,
                                                ws.table_height + cfg.safety.max_palm_height))
            self.initial: Any = VisionInitialPolicy(grasp, ws.table_height, tuple(ws.center), tuple(ws.size),
                                                    turn_after=TURN_AFTER)
        else:
            self.initial = initial_policy(cfg)
        self.make_filter = filter_factory(cfg)

    def root(self, regrasps: int) -> py_trees.behaviour.Behaviour:
        """One episode: [Scan, Localize,] InitialGrasp, LiftTest, (Adjust, LiftTest) x regrasps, PutAway, under
        the tree's fault guard, with its SafeStop."""
        cfg, g = self.cfg, self.cfg.grasp
        ws, t = cfg.workspace, cfg.run.grasp_timeout_s
        close_blackboard_to_decisions()
        steps: list[py_trees.behaviour.Behaviour] = []
        if not self.camera:
            steps += [StageTimeout(ScanWorkspace(cfg.scan, self.make_filter, tuple(ws.center), tuple(ws.size),
                                                 ws.table_height, probe_geometry()), cfg.run.scan_timeout_s),
                      Localize()]
        steps += [StageTimeout(InitialGrasp(self.initial, g, self.limits), t),
                  StageTimeout(LiftTest(g, name="Lift 1"), t)]
        for k in range(regrasps):
            steps += [StageTimeout(Adjust(RandomRegrasp(), g, self.limits, name=f"Re-grasp {k + 1}"), t),
                      StageTimeout(LiftTest(g, name=f"Lift {k + 2}"), t)]
        steps.append(StageTimeout(PutAway(g, self.limits, tuple(ws.center), tuple(ws.size), cfg.collect.put_away,
                                          self.check, self.clear_pose()), t))
        pipeline = py_trees.composites.Sequence("Collect", memory=True, children=steps)
        return py_trees.composites.Selector("Episode", memory=True, children=[fault_guard(pipeline), SafeStop()])


# --- recording --------------------------------------------------------------------------------------------
def scaled_frame(frame: Any, scale: int, depth: bool) -> dict[str, np.ndarray]:
    """A camera frame as the dataset stores it: every ``scale``-th pixel, the intrinsics scaled alike."""
    k = np.array(frame.intrinsics, dtype=np.float64)
    k[:2] /= scale
    images = {"rgb": np.ascontiguousarray(frame.rgb[::scale, ::scale]), "intrinsics": k,
              "camera_to_world": np.asarray(frame.camera_to_world, np.float64)}
    if depth:
        images["depth"] = np.ascontiguousarray(frame.depth[::scale, ::scale], dtype=np.float32)
    return images


class FrameRecorder:
    """The camera's frames at the grasp events (``before``, ``during``, ``after``), per interaction: a
    ``before`` starts an interaction's frames (again, when the arm refused the pose after it)."""

    def __init__(self, camera: Any, scale: int, depth: bool) -> None:
        self.camera, self.scale, self.depth = camera, scale, depth
        self.frames: list[dict[str, dict[str, np.ndarray]]] = []

    def capture(self) -> dict[str, np.ndarray]:
        return scaled_frame(self.camera.capture(), self.scale, self.depth)

    def on_event(self, name: str) -> None:
        if name not in EVENTS:
            return
        if name == "before" and (not self.frames or "during" in self.frames[-1]):
            self.frames.append({})
        elif name == "before":
            self.frames[-1] = {}
        if self.frames:
            self.frames[-1][name] = self.capture()


@dataclass
class RealResult:
    """What a collection on the devices did."""

    out: Path
    shards: int
    episodes: int
    """Episodes collected by this call."""
    interactions: int
    wall_s: float
    paused: int = 0
    fault: str = ""
    """The safe stop's reason ("" when the plan was finished or the operator stopped)."""
    exit_code: int = 0
    """0; 1 after a safe stop; 130 or 143 when a signal (Ctrl-C, SIGTERM) was its cause."""
    stopped: str = ""
    """Why the operator stopped ("" otherwise)."""
    per_interaction_s: list[float] = field(default_factory=list)
    """Per episode collected, its wall time per grasp interaction (s)."""
    robot_per_interaction_s: list[float] = field(default_factory=list)
    """Per episode collected, its robot-clock time per grasp interaction (s): what the devices took."""
    labels: list[bool] = field(default_factory=list)
    """The lift test's label of every interaction collected, in order."""

    @property
    def done(self) -> bool:
        return not self.fault and not self.stopped


class RealCollector:
    """The collection on a :class:`~gws.app.wiring.Session` of devices (module docstring). ``on_event`` is
    called at every grasp event too (the emulated rehearsal's labeller watches the simulated world there)."""

    def __init__(self, cfg: Config, session: Session, operator: Operator, out: str | Path, seed: int, *,
                 say: Callable[[str], None] = print, on_event: Callable[[str], None] | None = None) -> None:
        self.cfg, self.session, self.operator, self.out, self.seed = cfg, session, operator, Path(out), seed
        self.say, self.extra_event = say, on_event
        self.plan = real_plan(cfg, seed)
        self.digest = plan_digest(cfg, seed, self.plan)
        self.robot = robot_line(cfg)
        self.materials = {o.name: o.material for objects in {cfg.collect.set1.objects, cfg.collect.set2.objects}
                          for o in read_objects(objects)}
        self.config_yaml = yaml.safe_dump(asdict(cfg), sort_keys=False)

    # --- the folder ------------------------------------------------------------------------------------------
    def done_episodes(self) -> dict[str, int]:
        """Per shard, how many of its planned episodes the folder holds (a prefix of the plan's, checked);
        :class:`CollectError` naming a shard file that does not read back as the plan says."""
        done: dict[str, int] = {}
        for shard in self.plan:
            path = self.out / shard.filename
            if not path.exists():
                done[shard.id] = 0
                continue
            try:
                with open_record(path) as f:
                    if f.attrs.get("plan_digest") != self.digest or f.attrs.get("shard_id") != shard.id:
                        raise CollectError(f"{path}: a shard of another plan or robot (digest "
                                           f"{f.attrs.get('plan_digest')!r}, expected {self.digest!r}); move it away")
                    ids = sorted(f["episodes"])
            except (RecordError, OSError, KeyError) as e:
                raise CollectError(f"{path}: damaged shard ({e}); move it away to collect it again") from None
            planned = [self.episode_id(shard, k) for k in range(len(shard.episodes))]
            if ids != planned[:len(ids)]:
                raise CollectError(f"{path}: holds episodes {', '.join(ids)}, not the plan's first {len(ids)}; "
                                   "move it away to collect it again")
            done[shard.id] = len(ids)
        return done

    @staticmethod
    def episode_id(shard: ShardPlan, k: int) -> str:
        return f"{shard.id}-{shard.episodes[k].index:03d}"

    def write_shard(self, shard: ShardPlan, entries: list[EpisodeEntry]) -> None:
        """The shard file rewritten whole (temporary file, then rename): the episodes it held, then ``entries``."""
        path = self.out / shard.filename
        attrs = {"dataset": DATASET_FORMAT, "shard_id": shard.id, "plan_digest": self.digest,
                 "n_episodes": len(shard.episodes), "robot": self.robot}
        with replacing(path) as tmp:
            write_episodes(tmp, entries, self.config_yaml, attrs=attrs)
            if path.exists():
                with h5py.File(path, "r") as old, h5py.File(tmp, "r+") as new:
                    for eid in old["episodes"]:
                        if eid not in new["episodes"]:
                            old.copy(old["episodes"][eid], new["episodes"], eid)

    # --- the run ---------------------------------------------------------------------------------------------
    def check_camera(self) -> tuple[float, float] | None:
        """One frame with depth from the camera, if the robot has one, before anything moves (one line else);
        where the camera is (x, y), from the frame's pose."""
        camera = self.session.robot.camera
        if camera is None:
            return None
        try:
            frame = camera.capture()
        except HalError as e:
            raise CollectError(f"camera: {e}: the vision initial grasp needs a frame with depth (gws-check --only "
                               "camera; or camera: {type: none} for touch localization)") from None
        depth = getattr(frame, "depth", None)
        if depth is None or not np.isfinite(np.asarray(depth, dtype=np.float64)).any():
            raise CollectError("camera: the frame holds no valid depth: the vision initial grasp needs it "
                               "(gws-check --only camera; or camera: {type: none} for touch localization)")
        pose = np.asarray(frame.camera_to_world, dtype=np.float64)
        return float(pose[0, 3]), float(pose[1, 3])

    def run(self) -> RealResult:
        t0 = time.perf_counter()
        prepare_folder(self.cfg, self.out, self.seed, self.plan, self.digest, robot=self.robot)
        done = self.done_episodes()
        todo = [(s, done[s.id]) for s in self.plan if done[s.id] < len(s.episodes)]
        n_todo = sum(sum(1 + e.regrasps for e in s.episodes[k:]) for s, k in todo)
        total = sum(s.interactions for s in self.plan)
        self.say(f"gws-collect: {self.out}: {total} interactions in the plan, {total - n_todo} already collected, "
                 f"{n_todo} to go on {self.robot}")
        result = RealResult(self.out, len(self.plan), 0, 0, 0.0)
        if not todo:
            result.wall_s = time.perf_counter() - t0
            return result
        robot = self.session.robot
        robot.connect()
        camera_xy = self.check_camera()  # before anything moves
        robot.activate()
        parts = CollectionParts(self.cfg, camera=robot.camera is not None, camera_xy=camera_xy)
        recorder = (FrameRecorder(robot.camera, self.cfg.collect.frame_scale, self.cfg.collect.depth)
                    if robot.camera is not None else None)
        names = list(dict.fromkeys(s.object_name for s in self.plan))
        current = None
        with Interrupt(ticking=False) as signals:
            try:
                for shard, k0 in todo:
                    if shard.object_name != current:
                        self.operator.place(self.object_to_place(shard, names))
                        current = shard.object_name
                    entries: list[EpisodeEntry] = []
                    for k in range(k0, len(shard.episodes)):
                        if self.operator.pause_requested():
                            result.paused += 1
                            self.say("gws-collect: paused")
                            self.operator.wait_resume()
                        if recorder is not None and not self.sees_object(robot.camera):
                            self.operator.place(self.object_to_place(shard, names, again=True))
                        entry, fault = self.episode(parts, shard, k, recorder, signals)
                        if fault:
                            result.fault, result.exit_code = fault, signals.exit_code or 1
                            break
                        entries.append(entry)
                        self.write_shard(shard, entries)
                        result.episodes += 1
                        result.interactions += len(entry.interactions)
                        result.per_interaction_s.append(entry.wall_time_s / len(entry.interactions))
                        result.robot_per_interaction_s.append(entry.sim_time_s / len(entry.interactions))
                        result.labels += [bool(i.success) for i in entry.interactions]
                        self.say(f"  {entry.id}: {len(entry.interactions)} grasps, held "
                                 f"{sum(i.success for i in entry.interactions)}, {entry.wall_time_s:.1f} s")
                    if result.fault:
                        break
            except OperatorQuit as e:
                result.stopped = str(e)
        result.wall_s = time.perf_counter() - t0
        return result

    def object_to_place(self, shard: ShardPlan, names: list[str], again: bool = False) -> ObjectToPlace:
        name = shard.object_name
        return ObjectToPlace(name, self.materials.get(name, ""), names.index(name), len(names), again)

    def sees_object(self, camera: Any) -> bool:
        ws = self.cfg.workspace
        return segment_object(camera.capture(), ws.table_height, tuple(ws.center), tuple(ws.size)) is not None

    def episode(self, parts: CollectionParts, shard: ShardPlan, k: int, recorder: FrameRecorder | None,
                signals: Interrupt) -> tuple[EpisodeEntry, str]:
        """One planned episode on its own tree; (its record, the safe stop's reason or "")."""
        ep = shard.episodes[k]
        rng = np.random.default_rng(ep.seed)
        robot = self.session.robot
        py_trees.blackboard.Blackboard.clear()
        board = DriverBoard("collect", ("records", "trace", "probes", "beliefs", "estimate"))
        root = parts.root(ep.regrasps)
        scene = None
        if recorder is not None:
            recorder.frames = []
            scene = recorder.capture()

        def on_event(name: str) -> None:
            if recorder is not None:
                recorder.on_event(name)
            if self.extra_event is not None:
                self.extra_event(name)

        tree = py_trees.trees.BehaviourTree(root)
        tree.setup(timeout=30.0, robot=robot, judge=self.session.judge, rng=rng, on_event=on_event)
        clock = robot.clock
        t_robot, t_wall = clock.now(), time.perf_counter()
        deadline = time.monotonic() + self.cfg.run.episode_timeout_s
        signals.ticking = True
        try:
            self._tick(tree, root, board, signals, deadline)
        finally:
            signals.ticking = False
        tree.shutdown()
        if root.status is not Status.SUCCESS:
            return EpisodeEntry(id="", seed=ep.seed, outcome="safe_stop", success=False, interactions=[]), \
                str(board.get("fault") or "the collection's tree failed")
        return self._entry(shard, k, board, recorder, scene, clock.now() - t_robot, time.perf_counter() - t_wall), ""

    def _tick(self, tree: Any, root: Any, board: DriverBoard, signals: Interrupt, deadline: float) -> None:
        """Ticks the episode's tree at ``run.tick_hz`` of robot time until it ends (a signal or the episode's
        time limit: its safe stop)."""
        clock, period = self.session.robot.clock, 1.0 / self.cfg.run.tick_hz
        while True:
            if signals.count:
                board.raise_fault(signals.reason)
            if time.monotonic() > deadline:
                board.raise_fault(f"episode timed out after {self.cfg.run.episode_timeout_s:g} s")
            tree.tick()
            if root.status is not Status.RUNNING:
                return
            clock.sleep(period)

    def _entry(self, shard: ShardPlan, k: int, board: DriverBoard, recorder: FrameRecorder | None,
               scene: dict[str, np.ndarray] | None, robot_s: float, wall_s: float) -> EpisodeEntry:
        """The episode's record from what its tree recorded (the trials' records and trace, the scans)."""
        ep, robot = shard.episodes[k], self.session.robot
        records: list[GraspRecord] = board.get("records", []) or []
        trace = board.get("trace", []) or []
        frames = recorder.frames if recorder is not None else []
        interactions = []
        for j, record in enumerate(records):
            adjustment = None
            if j > 0:  # as executed (after the limits), as the simulated collection records it
                prev, delta = records[j - 1].pose, (trace[j].get("adjustment") or (0.0, 0.0, 0.0, 0.0))
                adjustment = [record.pose.x - prev.x, record.pose.y - prev.y, record.pose.z - prev.z,
                              float(delta[3])]
            f = dict(frames[j]) if j < len(frames) else {}
            if j == 0 and scene is not None:
                f["scene"] = scene
            interactions.append(InteractionEntry(
                kind="initial" if j == 0 else "regrasp", pose=tuple(record.pose.as_array()), mode=record.mode.label,
                mode_index=mode_index(record.mode), t=record.t, haptics=record.haptics, controls=record.controls,
                success=bool(record.success), events=dict(record.events), adjustment=adjustment, frames=f,
                object_pose=None, rate_hz=float(robot.sensors.rate_hz), lifted=record.lifted))
        name = shard.object_name
        entry = EpisodeEntry(
            id=self.episode_id(shard, k), seed=ep.seed, outcome="collected",
            success=bool(interactions[-1].success) if interactions else False, interactions=interactions,
            probes=board.get("probes", []) or [], beliefs=board.get("beliefs", []) or [],
            estimate=board.get("estimate"),
            object_name=name, object_material=self.materials.get(name, ""), object_set=Path(shard.objects).stem,
            fault="", sim_time_s=robot_s, wall_time_s=wall_s, collection=shard.collection)
        return entry


@contextmanager
def opened(session: Session) -> Iterator[Session]:
    """The session, closed with the safe stop whatever happens (the problems of the close are logged)."""
    try:
        yield session
    finally:
        for problem in session.close():
            log.warning("closing the robot: %s", problem)


__all__ = ["CollectionParts", "FrameRecorder", "LabObject", "PutAway", "RealCollector", "RealResult", "opened",
           "read_objects", "real_plan", "robot_line", "with_objects"]
