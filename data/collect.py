"""The visio-haptic grasping dataset: the paper's collection protocol in simulation (SPEC section 6).

A collection is a *plan* and a folder of *shards*. The plan follows from the config's ``collect`` section
and the seed alone: for each set (Set 1: every training object, 50-55 initial grasps each, one random
re-grasp each; Set 2: seven objects over the seven materials, 80-100 initial grasps each, 2-3 re-grasps
each) and each object, the number of initial grasps, and for each initial grasp (an *episode*) the number
of re-grasps and its own seed. Consecutive episodes of one object form a shard of ``shard_episodes``.

A shard is collected by one worker on a fresh simulated robot seeded from the shard, and written whole
(temporary file, then rename) as one HDF5 record (:mod:`gws.data.records`). So:

- the dataset depends on the seed and config only, not on the number of workers or the machine's pace;
- killing collection loses at most the shards in flight (one per worker); re-running the same command
  finds the finished shards, checks them, and collects only the rest;
- a shard that exists but does not read back as the plan says (damaged, or from another plan) stops the
  command with its name; ``repair`` moves it to ``DIR/damaged/`` and collects it again.

Each episode: the object is placed at a random pose, the head camera's depth image gives a vision-style
initial grasp (:class:`~gws.planners.vision.VisionGraspPolicy`), then each re-grasp applies a uniform
random adjustment within the SPEC ranges to the previous grasp. Every interaction records its haptics
and controls at 100 Hz, its pose, adjustment, label, the object's true pose, and RGB(-D) frames at four
events: ``scene`` (before anything moves), ``before`` (hand above the grasp), ``during`` (fingers
closed), ``after`` (lifted and held).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import math
import multiprocessing
import os
import queue as queue_mod
import shutil
import time
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from gws.app.config import CollectSet, Config, ConfigError
from gws.data.atomic import write_json
from gws.data.records import EpisodeEntry, InteractionEntry, RecordError, open_record, write_episodes
from gws.hal.types import mode_index

log = logging.getLogger(__name__)

MANIFEST = "manifest.json"
DATASET_FORMAT = "gws-dataset"
SET_NAMES = ("set1", "set2")
EVENTS = ("scene", "before", "during", "after")
MAX_PLACEMENTS = 10
"""Placements of an object tried until the camera sees it (it can roll against a wall)."""
MAX_DRAWS = 30
"""Vision grasps redrawn while the arm refuses the pose (fingers into a wall), per placement."""
MAX_REGRASP_DRAWS = 100
"""Adjustments redrawn while the arm refuses the re-grasp (a refusal costs no physics, only a sweep test).
When none is reachable (the previous grasp lies against a wall, turned so that no dtheta within +-pi/4
frees the fingers) the episode keeps the interactions it has, and says so in its ``fault`` attribute."""


class CollectError(RuntimeError):
    """Collection cannot go on: the folder holds another plan, a shard is damaged, a worker died."""


@dataclass(frozen=True)
class EpisodePlan:
    index: int
    """Initial-grasp index within the object."""
    regrasps: int
    seed: int


@dataclass(frozen=True)
class ShardPlan:
    id: str
    collection: str
    objects: str
    object_index: int
    object_name: str
    seed: int
    episodes: tuple[EpisodePlan, ...]

    @property
    def interactions(self) -> int:
        return sum(1 + e.regrasps for e in self.episodes)

    @property
    def filename(self) -> str:
        return f"{self.id}.h5"


def _seed(*parts: int) -> int:
    """A 63-bit seed from integers, through numpy's SeedSequence (stable across versions)."""
    return int(np.random.SeedSequence([int(p) for p in parts]).generate_state(2, np.uint32).view(np.uint64)[0] >> 1)


def _check_set(cfg: Config, cset: CollectSet, where: str) -> list[tuple[int, str]]:
    """The (index, name) of the set's objects to collect; :class:`ConfigError` (naming the key and
    ``cfg.source``) for a [lo, hi] with lo > hi or an ``only`` name the object set does not hold: what
    the schema cannot check by itself (it checks each count >= 0)."""
    from gws.sim_backend.objects import load_object_set

    for key in ("grasps", "regrasps"):
        lo, hi = getattr(cset, key)
        if lo > hi:
            raise ConfigError(cfg.source, f"{where}.{key}", getattr(cset, key), "[lo, hi] with lo <= hi",
                              "is not a range")
    names = [o.name for o in load_object_set(cset.objects).objects]
    if not cset.only:
        return list(enumerate(names))
    missing = [n for n in cset.only if n not in names]
    if missing:
        raise ConfigError(cfg.source, f"{where}.only", cset.only, f"names of objects of {cset.objects} "
                          f"({', '.join(names)})", f"names {', '.join(missing)}, which {cset.objects} does not hold")
    return [(names.index(n), n) for n in cset.only]


def make_plan(cfg: Config, seed: int) -> list[ShardPlan]:
    """Every shard of the protocol, in a fixed order, from the config and the seed alone. Raises
    :class:`ConfigError` for a set the schema passed but that cannot be collected (see :func:`_check_set`)."""
    shards: list[ShardPlan] = []
    per_shard = int(cfg.collect.shard_episodes)
    for set_i, set_name in enumerate(SET_NAMES):
        cset: CollectSet = getattr(cfg.collect, set_name)
        (g_lo, g_hi), (r_lo, r_hi) = cset.grasps, cset.regrasps
        for obj_i, name in _check_set(cfg, cset, f"collect.{set_name}"):
            rng = np.random.default_rng(_seed(seed, set_i, obj_i))
            n = int(rng.integers(g_lo, g_hi + 1))
            eps = [EpisodePlan(k, int(rng.integers(r_lo, r_hi + 1)), _seed(seed, set_i, obj_i, k))
                   for k in range(n)]
            for c in range(math.ceil(n / per_shard)):
                chunk = tuple(eps[c * per_shard:(c + 1) * per_shard])
                shards.append(ShardPlan(f"{set_name}-{obj_i:03d}-{name}-{c:03d}", set_name, cset.objects, obj_i,
                                        name, _seed(seed, set_i, obj_i, 1_000_000 + c), chunk))
    return shards


def plan_digest(cfg: Config, seed: int, plan: list[ShardPlan]) -> str:
    """What makes two collections the same dataset: the whole config but for how it runs, and the plan."""
    data = asdict(cfg)
    data.pop("source", None)
    data["collect"].pop("workers", None)
    data["run"] = {}
    text = json.dumps({"config": data, "seed": seed, "plan": [asdict(s) for s in plan]}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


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
        from gws.app.wiring import SimSession, pose_limits
        from gws.planners.vision import VisionGraspPolicy

        self.cfg, self.shard = cfg, shard
        self.session = SimSession(cfg, gui=False, seed=shard.seed, objects=shard.objects)
        self.session.start()
        if self.session.robot.camera is None:
            raise CollectError("collection needs the simulated camera (camera.type: sim)")
        self.robot, self.world = self.session.robot, self.session.world
        c = cfg.collect
        # the recorded frames come from a second camera at the stored resolution (rendering costs per
        # pixel); the robot's camera, at full resolution, is the vision policy's
        from gws.sim_backend.camera import SimCamera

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

    def close(self) -> None:
        self.session.close()

    def _object_pose(self) -> list[float] | None:
        pose = self.world.object_pose()
        if pose is None:
            return None
        yaw = float(self.world.client.getEulerFromQuaternion(pose[1])[2])
        return [float(pose[0][0]), float(pose[0][1]), float(pose[0][2]), yaw]

    def _grasp(self, pose: Any, mode: Any, kind: str, adjustment: Any,
               scene: dict[str, np.ndarray] | None = None) -> tuple[Any, InteractionEntry | None]:
        from gws.hal.interaction import run_grasp

        rec = _Recorder(self.recording_camera, bool(self.cfg.collect.depth))
        object_pose = self._object_pose()
        if scene is None:
            rec.capture("scene")
        else:
            rec.frames["scene"] = scene
        record = run_grasp(self.robot, pose, mode, self.cfg.grasp, self.session.judge,
                           on_event=lambda name: rec.capture(name) if name in EVENTS else None)
        if not record.reachable:
            return record, None
        entry = InteractionEntry(kind=kind, pose=tuple(record.pose.as_array()), mode=record.mode.label,
                                 mode_index=mode_index(record.mode), t=record.t, haptics=record.haptics,
                                 controls=record.controls, success=bool(record.success), events=record.events,
                                 adjustment=None if adjustment is None else [float(v) for v in adjustment],
                                 frames=rec.frames, object_pose=object_pose)
        return record, entry

    def episode(self, ep: EpisodePlan) -> EpisodeEntry:
        from gws.planners.grasp_sampler import random_regrasp
        from gws.planners.vision import segment_object

        rng = np.random.default_rng(ep.seed)
        ws = self.cfg.workspace
        t_sim, t_wall = self.robot.clock.now(), time.perf_counter()
        truth, record, entry = None, None, None
        for _ in range(MAX_PLACEMENTS):  # a new placement when the camera misses it or no grasp is reachable
            truth = self.session.begin_episode(self.shard.object_index, rng)
            view = segment_object(self.robot.camera.capture(), ws.table_height, tuple(ws.center), tuple(ws.size))
            if view is None:
                continue
            scene = frame_arrays(self.recording_camera.capture(), bool(self.cfg.collect.depth))
            for k in range(MAX_DRAWS):
                pose, mode = self.vision(view, rng, turned=k >= MAX_DRAWS // 3)  # blocked by a wall: turn
                record, entry = self._grasp(pose, mode, "initial", None, scene)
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
        for _ in range(ep.regrasps):
            previous = record
            entry = None
            for _ in range(MAX_REGRASP_DRAWS):
                target, delta = random_regrasp(previous.pose, rng)
                record, entry = self._grasp(self.clip(target), previous.mode, "regrasp", delta)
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


def check_shard(path: Path, shard: ShardPlan, digest: str) -> str | None:
    """``None`` when ``path`` is a complete shard of this plan, else what is wrong with it."""
    try:
        with open_record(path) as f:
            if f.attrs.get("plan_digest") != digest:
                return f"belongs to another plan (digest {f.attrs.get('plan_digest')!r}, expected {digest!r})"
            if f.attrs.get("shard_id") != shard.id:
                return f"holds shard {f.attrs.get('shard_id')!r}"
            n = len(f["episodes"])
            if n != len(shard.episodes):
                return f"holds {n} episodes, the plan has {len(shard.episodes)}"
            for eid in f["episodes"]:
                for j in f["episodes"][eid]["interactions"]:
                    f["episodes"][eid]["interactions"][j]["haptics"][-1:]
    except (RecordError, OSError, KeyError) as e:
        return f"cannot be read ({e})"
    return None


def _read_manifest(out: Path) -> dict[str, Any] | None:
    path = out / MANIFEST
    if not path.exists():
        return None
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise CollectError(f"{path}: not a readable manifest ({e}); move it away to start afresh") from e
    if data.get("format") != DATASET_FORMAT:
        raise CollectError(f"{path}: format {data.get('format')!r}, expected {DATASET_FORMAT!r}")
    return data


def pending_shards(cfg: Config, out: Path, seed: int, *,
                   repair: bool = False) -> tuple[list[ShardPlan], list[ShardPlan], str, list[str]]:
    """Checks the folder against the plan: the plan, the shards still to collect, the digest, the repaired
    names."""
    plan = make_plan(cfg, seed)
    digest = plan_digest(cfg, seed, plan)
    manifest = _read_manifest(out)
    if manifest is not None and manifest.get("plan_digest") != digest:
        raise CollectError(f"{out}: holds a dataset of another plan (seed {manifest.get('seed')}, digest "
                           f"{manifest.get('plan_digest')}; now seed {seed}, digest {digest}): the config or seed "
                           "changed. Use another --out, or restore that config.")
    out.mkdir(parents=True, exist_ok=True)
    for stale in out.glob(".*.part"):
        stale.unlink()
    write_json(out / MANIFEST, {"format": DATASET_FORMAT, "seed": seed, "plan_digest": digest,
                                "shards": len(plan), "interactions": sum(s.interactions for s in plan),
                                "config": yaml.safe_dump(asdict(cfg), sort_keys=False)})
    todo, repaired = [], []
    for shard in plan:
        path = out / shard.filename
        if not path.exists():
            todo.append(shard)
            continue
        problem = check_shard(path, shard, digest)
        if problem is None:
            continue
        if not repair:
            raise CollectError(f"{path}: damaged shard: {problem}. Re-run with --repair to move it to "
                               f"{out / 'damaged'}/ and collect it again.")
        (out / "damaged").mkdir(exist_ok=True)
        shutil.move(str(path), str(out / "damaged" / shard.filename))
        repaired.append(shard.filename)
        todo.append(shard)
    return plan, todo, digest, repaired


def default_workers() -> int:
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1)


def collect(cfg: Config, out: str | Path, seed: int, *, workers: int | None = None, repair: bool = False,
            ray_address: str | None = None, on_start: Callable[[int, int, int | None], None] | None = None,
            on_progress: Callable[[int], None] | None = None) -> CollectResult:
    """Collects what the plan still lacks in ``out`` on ``workers`` processes (default ``collect.workers``,
    0 there: one per core; never more than the shards to collect). ``on_start(interactions to do,
    interactions in all, worker processes used)`` is called once (the workers are ``None`` on Ray);
    ``on_progress(n)`` as each episode's ``n`` interactions finish."""
    t0 = time.perf_counter()
    out = Path(out)
    plan, todo, digest, repaired = pending_shards(cfg, out, seed, repair=repair)
    total = sum(s.interactions for s in plan)
    n_todo = sum(s.interactions for s in todo)
    n_workers = min(workers or cfg.collect.workers or default_workers(), len(todo))
    if on_start is not None:
        on_start(n_todo, total, None if ray_address is not None else n_workers)
    if ray_address is not None:
        _collect_ray(cfg, todo, out, digest, ray_address, on_progress)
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
    ctx = multiprocessing.get_context("spawn")
    progress = ctx.Queue()
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_init_worker,
                             initargs=(progress,)) as pool:
        futures = {pool.submit(collect_shard, cfg, s, str(out), digest): s for s in todo}
        pending = set(futures)
        try:
            while pending:
                done, pending = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
                _drain(progress, on_progress)
                for fut in done:
                    fut.result()
        except BrokenProcessPool as e:
            raise CollectError(f"a collection worker died ({e}); the shards already written are kept: "
                               "re-run the same command to continue") from e
        except BaseException:
            for fut in pending:
                fut.cancel()
            raise
    _drain(progress, on_progress)


def _collect_ray(cfg: Config, todo: list[ShardPlan], out: Path, digest: str, address: str,
                 on_progress: Callable[[int], None] | None) -> None:
    """The same shards as Ray tasks on a cluster; ``out`` must be a folder every node can write."""
    try:
        import ray
    except ImportError:
        raise CollectError("--ray needs the optional dependency: pip install 'gws[cluster]'") from None
    ray.init(address=address, ignore_reinit_error=True, log_to_driver=False)
    try:
        task = ray.remote(collect_shard)
        refs = {task.remote(cfg, s, str(out), digest): s for s in todo}
        pending = list(refs)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                ray.get(ref)  # raises what the task raised
                if on_progress is not None:
                    on_progress(refs[ref].interactions)
    finally:
        ray.shutdown()
