"""Collecting the visio-haptic grasping dataset: the paper's collection protocol in simulation
(docs/method.md#the-dataset).

A collection is a *plan* and a folder of *shards*. The plan follows from the config's ``collect`` section
and the seed alone: for each set (Set 1: every training object, 50-55 initial grasps each, one random
re-grasp each; Set 2: seven objects over the seven materials, 80-100 initial grasps each, 2-3 re-grasps
each) and each object, the number of initial grasps, and for each initial grasp (an *episode*) the number
of re-grasps and its own seed. Consecutive episodes of one object form a shard of ``shard_episodes``.

A shard is collected by one worker on a fresh simulated robot seeded from the shard, and written whole
(temporary file, then rename) as one HDF5 record (:mod:`gws.data.records`). So:

- the dataset depends on the seed and config only, not on the number of workers or the machine's pace;
- on a Ray cluster the shards travel back to the driver, which alone writes the folder (docs/cluster.md);
- killing collection loses at most the shards in flight (one per worker); re-running the same command
  finds the finished shards, checks them, and collects only the rest;
- a shard that exists but does not read back as the plan says (damaged, or from another plan) stops the
  command with its name; ``repair`` moves it to ``DIR/damaged/`` and collects it again.

Each episode: the object is placed at a random pose, the head camera's depth image gives a vision-style
initial grasp (:class:`~gws.planners.vision.VisionGraspPolicy`), then each re-grasp applies a uniform
random adjustment within the re-grasp ranges (docs/method.md#re-grasping) to the previous grasp. Every
interaction records its haptics and controls at 100 Hz, its pose, adjustment, label, the object's true
pose, and RGB(-D) frames at four events: ``scene`` (before anything moves), ``before`` (hand above the
grasp), ``during`` (fingers closed), ``after`` (lifted and held). The labeller also records two pieces of
the simulator's truth per interaction (:class:`~gws.sim_backend.truth_monitor.TruthMonitor`, never read by
a decision): whether the fingers touched the object before the lift, and the largest force a guarded move
put on the table or walls (``gws-data info`` counts both). :func:`gws.app.wiring.watch_truth` and
:func:`~gws.app.wiring.truth_fields` give the ``gws-run`` record path the same.
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import multiprocessing
import queue as queue_mod
import tempfile
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from gws.app.config import Config, build_policy
from gws.app.runner import Runner, WorkerLost, default_jobs, ray_session, run_units
from gws.app.wiring import SimSession, pose_limits
from gws.config.atomic import replacing
from gws.data.plan import (
    DATASET_FORMAT,
    EVENTS,
    MAX_DRAWS,
    MAX_PLACEMENTS,
    MAX_REGRASP_DRAWS,
    CollectError,
    EpisodePlan,
    ShardPlan,
    pending_shards,
)
from gws.data.records import EpisodeEntry, InteractionEntry, write_episodes
from gws.hal.robot import deciding
from gws.hal.types import mode_index
from gws.planners.grasp_sampler import RandomGraspPolicy, random_regrasp
from gws.planners.vision import VisionGraspPolicy, segment_object
from gws.sim_backend.camera import SimCamera
from gws.sim_backend.truth_monitor import TruthMonitor
from gws.skills.interaction import run_grasp
from gws.skills.release import RELEASE_S, Release

log = logging.getLogger(__name__)


# --- the labeller's truth ----------------------------------------------------------------------------------
# --- one shard, in a worker process ------------------------------------------------------------------------
class _Recorder:
    """Camera frames at the interaction's events, with the camera's intrinsics and pose beside each."""

    def __init__(self, camera: Any, depth: bool) -> None:
        self.camera, self.depth = camera, depth
        self.frames: dict[str, dict[str, np.ndarray]] = {}

    def capture(self, event: str) -> None:
        self.frames[event] = frame_arrays(self.camera.capture(), self.depth)


def frame_arrays(frame: Any, depth: bool) -> dict[str, np.ndarray]:
    images = {"rgb": np.ascontiguousarray(frame.rgb), "intrinsics": np.asarray(frame.intrinsics, np.float64),
              "camera_to_world": np.asarray(frame.camera_to_world, np.float64)}
    if depth:
        images["depth"] = np.ascontiguousarray(frame.depth, dtype=np.float32)
    return images


class ShardCollector:
    """One fresh simulated robot collecting the episodes of one shard."""

    def __init__(self, cfg: Config, shard: ShardPlan) -> None:
        self.cfg, self.shard = cfg, shard
        self.session = SimSession(cfg, gui=False, seed=shard.seed, objects=shard.objects)
        self.session.start()
        if self.session.robot.camera is None:
            raise CollectError("collection needs the simulated camera (camera.type: sim)")
        self.robot, self.world = self.session.robot, self.session.world
        c = cfg.collect
        # the recorded frames come from a second camera at the stored resolution (rendering costs per
        # pixel); the robot's camera, at full resolution, is the vision policy's
        small = dataclasses.replace(cfg.camera, width=max(8, cfg.camera.width // c.frame_scale),
                                    height=max(8, cfg.camera.height // c.frame_scale))
        self.recording_camera = SimCamera(self.world.client, small, clock=self.robot.clock)
        self.recording_camera.connect()
        ws = cfg.workspace
        self.vision = VisionGraspPolicy(ws.table_height, xy_sigma=c.vision_xy_sigma, theta_sigma=c.vision_theta_sigma,
                                        z_sigma=c.vision_z_sigma, explore=c.vision_explore,
                                        z_limits=(ws.table_height + cfg.safety.min_palm_height,
                                                  ws.table_height + cfg.safety.max_palm_height))
        self.clip = pose_limits(cfg)
        self.random = RandomGraspPolicy(ws.table_height)
        self.truth = TruthMonitor(self.world, self.robot.arm)
        """The labeller's truth (touch before the lift, peak static force), reset before each grasp."""
        self.encoder: Any = None
        self.policy: Any = None
        if c.regrasp == "learned":  # collect.regrasp: learned: the loop's own policy (built as the tree builds it)
            from gws.models.decisions import build_learned_regrasp  # torch: only when asked for
            from gws.models.settings import PAPER_STEP, LearnedRegraspOptions
            self.encoder = build_policy(cfg.policy.encoder, cfg)
            # its steps within the range the data's bins cut (the paper's), so each is binned as it was applied
            options = LearnedRegraspOptions(checkpoint=c.regrasp_checkpoint, **PAPER_STEP)
            self.policy = build_learned_regrasp(options, cfg)
        self.choices: list[tuple[str, np.ndarray]] = []
        """collect.regrasp: learned: per re-grasp, who chose the adjustment (policy / explore / fallback) and it."""

    def close(self) -> None:
        self.truth.close()
        self.session.close()

    def _object_pose(self) -> list[float] | None:
        pose = self.world.object_pose()
        if pose is None:
            return None
        yaw = float(self.world.client.getEulerFromQuaternion(pose[1])[2])
        return [float(pose[0][0]), float(pose[0][1]), float(pose[0][2]), yaw]

    def _grasp(self, pose: Any, mode: Any, kind: str, adjustment: Any,
               scene: dict[str, np.ndarray] | None = None, lift: bool = True) -> tuple[Any, InteractionEntry | None]:
        rec = _Recorder(self.recording_camera, bool(self.cfg.collect.depth))
        object_pose = self._object_pose()
        if scene is None:
            rec.capture("scene")
        else:
            rec.frames["scene"] = scene
        self.truth.reset()
        record = run_grasp(self.robot, pose, mode, self.cfg.grasp, self.session.judge,
                           on_event=lambda name: rec.capture(name) if name in EVENTS else None,
                           pause_before_lift=not lift)
        if not record.reachable:
            return record, None
        truth = self.truth.interaction_truth(record)
        if not lift:  # let go as the tree's Adjust does: lower, open, rise
            g = self.cfg.grasp
            release = Release.put_down(self.robot, record.pose, g.close_force, g.approach_height, g.close_s)
            for _ in range(int(10 * (RELEASE_S + g.close_s) * self.robot.sensors.rate_hz)):
                if release.update():
                    break
                self.robot.clock.sleep(1.0 / float(self.robot.sensors.rate_hz))
        entry = InteractionEntry(kind=kind, pose=tuple(record.pose.as_array()), mode=record.mode.label,
                                 mode_index=mode_index(record.mode), t=record.t, haptics=record.haptics,
                                 controls=record.controls, success=bool(record.success), events=record.events,
                                 adjustment=None if adjustment is None else [float(v) for v in adjustment],
                                 frames=rec.frames, object_pose=object_pose,
                                 rate_hz=float(self.robot.sensors.rate_hz), lifted=lift, **truth)
        return record, entry

    def _learned_adjustment(self, previous: Any, rng: np.random.Generator) -> np.ndarray:
        """collect.regrasp: learned: pi_regrasp on H of ``previous``'s pre-lift window (what the loop sees before
        it lets go), or with probability collect.regrasp_explore a uniform random adjustment."""
        if rng.random() < float(self.cfg.collect.regrasp_explore):
            _, delta = random_regrasp(previous.pose, rng)
            self.choices.append(("explore", np.asarray(delta, np.float64)))
            return np.asarray(delta, np.float64)
        seen = pre_lift(previous)
        with deciding("collection: learned re-grasp"):
            h = self.encoder.encode(seen)
            delta = np.asarray(self.policy.adjustment(h, seen, rng), np.float64)
        self.choices.append(("policy", delta))
        return delta

    def episode(self, ep: EpisodePlan) -> EpisodeEntry:
        rng = np.random.default_rng(ep.seed)
        ws = self.cfg.workspace
        t_sim, t_wall = self.robot.clock.now(), time.perf_counter()
        truth, record, entry = None, None, None
        c = self.cfg.collect
        lift_first = c.lift_all or ep.regrasps == 0
        for _ in range(MAX_PLACEMENTS):  # a new placement when the camera misses it or no grasp is reachable
            truth = self.session.begin_episode(self.shard.object_index, rng)
            view = segment_object(self.robot.camera.capture(), ws.table_height, tuple(ws.center), tuple(ws.size))
            if view is None and c.initial == "vision":
                continue
            scene = frame_arrays(self.recording_camera.capture(), bool(self.cfg.collect.depth))
            for k in range(MAX_DRAWS):
                if c.initial == "random" and truth.xy is not None:  # around the true position (oracle location)
                    pose, mode = self.random(truth.xy[0], truth.xy[1], rng=rng)
                else:
                    with deciding("collection: vision grasp"):  # it reads the depth image alone
                        pose, mode = self.vision(view, rng, turned=k >= MAX_DRAWS // 3)  # blocked by a wall: turn
                record, entry = self._grasp(self.clip(pose), mode, "initial", None, scene, lift=lift_first)
                if entry is not None:
                    break
            if entry is not None:
                break
        if entry is None or truth is None or record is None:
            raise CollectError(f"{self.shard.object_name}: no placement in {MAX_PLACEMENTS} that the camera saw "
                               f"and a vision grasp could reach ({MAX_DRAWS} draws each)")
        interactions: list[InteractionEntry] = []
        interactions.append(entry)
        note = ""
        for n in range(ep.regrasps):
            previous = record
            entry = None
            lift = c.lift_all or n == ep.regrasps - 1
            learned = self._learned_adjustment(previous, rng) if self.policy is not None else None
            for draw in range(MAX_REGRASP_DRAWS):
                if learned is not None and draw == 0:  # the policy's (or exploration's) first; then uniform draws
                    delta = learned
                    target = previous.pose.offset(*(float(v) for v in delta))
                else:
                    target, delta = random_regrasp(previous.pose, rng)
                    if learned is not None:
                        self.choices.append(("fallback", np.asarray(delta, np.float64)))
                pose = self.clip(target)  # the box, the grasp floor, the open fingers off the walls
                done = np.array([pose.x - previous.pose.x, pose.y - previous.pose.y, pose.z - previous.pose.z,
                                 delta[3]])  # the adjustment as executed: the label's action
                record, entry = self._grasp(pose, previous.mode, "regrasp", done, lift=lift)
                if entry is not None:
                    break
            if entry is None:
                note = (f"re-grasps stopped after {len(interactions)} interactions: none of {MAX_REGRASP_DRAWS} "
                        "adjustments was reachable")
                log.warning("%s episode %d: %s", self.shard.id, ep.index, note)
                break
            interactions.append(entry)
        return EpisodeEntry(
            id=f"{self.shard.id}-{ep.index:03d}", seed=ep.seed, outcome="collected",
            success=bool(interactions[-1].success), interactions=interactions, object_name=truth.name,
            object_material=truth.material, object_set=truth.set_name, object_group=truth.group,
            true_pose=truth.pose, fault=note, sim_time_s=self.robot.clock.now() - t_sim,
            wall_time_s=time.perf_counter() - t_wall, collection=self.shard.collection)


def pre_lift(record: Any) -> Any:
    """``record`` as the loop sees it before the lift: the samples and events up to the lift, no label."""
    lift = float(record.events["lift"])
    keep = np.asarray(record.t) <= lift
    return dataclasses.replace(record, t=record.t[keep], haptics=record.haptics[keep], controls=record.controls[keep],
                               events={k: v for k, v in record.events.items() if v <= lift}, success=None)


_PROGRESS: Any = None


def _init_worker(progress: Any) -> None:
    global _PROGRESS
    _PROGRESS = progress
    logging.getLogger("gws").setLevel(logging.WARNING)


def collect_shard(cfg: Config, shard: ShardPlan, out: str, digest: str) -> None:
    """Collects ``shard`` and writes ``out/<shard id>.h5`` atomically."""
    collector = ShardCollector(cfg, shard)
    episodes = []
    try:
        for ep in shard.episodes:
            episodes.append(collector.episode(ep))
            if _PROGRESS is not None:
                _PROGRESS.put(len(episodes[-1].interactions))
    finally:
        collector.close()
    path = Path(out) / shard.filename
    write_episodes(path, episodes, yaml.safe_dump(asdict(cfg), sort_keys=False),
                   attrs={"dataset": DATASET_FORMAT, "shard_id": shard.id, "plan_digest": digest,
                          "n_episodes": len(shard.episodes)})


# --- the whole collection ----------------------------------------------------------------------------------
@dataclass
class CollectResult:
    out: Path
    shards: int
    collected: int
    """Shards collected by this call (the rest were already there)."""
    interactions: int
    wall_s: float
    repaired: list[str] = field(default_factory=list)


def collect(cfg: Config, out: str | Path, seed: int, *, workers: int | None = None, repair: bool = False,
            ray_address: str | None = None, ray_shared: bool = False,
            on_start: Callable[[int, int, int | None], None] | None = None,
            on_progress: Callable[[int], None] | None = None) -> CollectResult:
    """Collects what the plan still lacks in ``out`` on ``workers`` processes (default ``collect.workers``,
    0 there: one per core; never more than the shards to collect). ``on_start(interactions to do,
    interactions in all, worker processes used)`` is called once (the workers are ``None`` on Ray);
    ``on_progress(n)`` as each episode's ``n`` interactions finish (as each shard's, on Ray).

    ``ray_address``: the shards run as tasks on that Ray cluster (:mod:`gws.app.runner`) and travel back to
    this process, which alone writes ``out``, unless ``ray_shared`` says every node sees ``out`` at the
    same path (then the workers write their shards there). :class:`~gws.app.runner.RunnerError` when the
    cluster cannot be reached."""
    t0 = time.perf_counter()
    out = Path(out)
    with ray_session(ray_address) if ray_address is not None else contextlib.nullcontext():  # before any write
        return _collect(cfg, out, seed, t0, workers, repair, ray_address, ray_shared, on_start, on_progress)


def _collect(cfg: Config, out: Path, seed: int, t0: float, workers: int | None, repair: bool, ray_address: str | None,
             ray_shared: bool, on_start: Callable[[int, int, int | None], None] | None,
             on_progress: Callable[[int], None] | None) -> CollectResult:
    plan, todo, digest, repaired = pending_shards(cfg, out, seed, repair=repair)
    total = sum(s.interactions for s in plan)
    n_todo = sum(s.interactions for s in todo)
    n_workers = min(workers or cfg.collect.workers or default_jobs(), len(todo))
    if on_start is not None:
        on_start(n_todo, total, None if ray_address is not None else n_workers)
    if ray_address is not None and todo:
        _collect_ray(cfg, todo, out, digest, ray_address, ray_shared, on_progress)
    elif todo:
        _collect_local(cfg, todo, out, digest, n_workers, on_progress)
    return CollectResult(out, len(plan), len(todo), n_todo, time.perf_counter() - t0, repaired)


def _drain(progress: Any, on_progress: Callable[[int], None] | None) -> None:
    while True:
        try:
            n = progress.get_nowait()
        except queue_mod.Empty:
            return
        if on_progress is not None:
            on_progress(n)


def _collect_local(cfg: Config, todo: list[ShardPlan], out: Path, digest: str, workers: int,
                   on_progress: Callable[[int], None] | None) -> None:
    progress = multiprocessing.get_context("spawn").Queue()
    try:
        run_units(collect_shard, [(cfg, s, str(out), digest) for s in todo], Runner(jobs=workers),
                  initializer=_init_worker, initargs=(progress,), on_tick=lambda: _drain(progress, on_progress),
                  isolate=True)
    except WorkerLost as e:
        raise CollectError(f"a collection worker died ({e.__cause__ or e}); the shards already written are kept: "
                           "re-run the same command to continue") from e


def collect_shard_bytes(cfg: Config, shard: ShardPlan, digest: str) -> bytes:
    """Collects ``shard`` into a temporary folder of the worker and returns the shard file's bytes: how a
    shard travels back to the driver when the workers do not share its file system."""
    with tempfile.TemporaryDirectory(prefix="gws-shard-") as tmp:
        collect_shard(cfg, shard, tmp, digest)
        return (Path(tmp) / shard.filename).read_bytes()


def _collect_ray(cfg: Config, todo: list[ShardPlan], out: Path, digest: str, address: str, shared: bool,
                 on_progress: Callable[[int], None] | None) -> None:
    """The same shards as Ray tasks on a cluster. Each task returns its shard's bytes and the driver alone
    writes them into ``out`` (atomically, as each arrives), unless ``shared``: then ``out`` is a folder every
    node sees at the same path and the workers write their shards there themselves."""
    out.mkdir(parents=True, exist_ok=True)

    def arrived(i: int, data: bytes | None) -> None:
        if data is not None:
            with replacing(out / todo[i].filename) as tmp:
                tmp.write_bytes(data)
        if on_progress is not None:
            on_progress(todo[i].interactions)

    try:
        if shared:
            run_units(collect_shard, [(cfg, s, str(out.resolve()), digest) for s in todo], Runner(ray_address=address),
                      on_result=arrived)
        else:
            run_units(collect_shard_bytes, [(cfg, s, digest) for s in todo], Runner(ray_address=address),
                      on_result=arrived)
    except WorkerLost as e:
        raise CollectError(f"{e}; the shards already written are kept: re-run the same command to continue") from None
