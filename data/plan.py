"""The collection plan of the visio-haptic dataset (docs/dataset.md) and the checks of a dataset folder.

A collection is a *plan* and a folder of *shards*. The plan follows from the config's ``collect`` section
and the seed alone: for each set (Set 1: every training object, 50-55 initial grasps each, one random
re-grasp each; Set 2: seven objects over the seven materials, 80-100 initial grasps each, 2-3 re-grasps
each) and each object, the number of initial grasps, and for each initial grasp (an *episode*) the number
of re-grasps and its own seed. Consecutive episodes of one object form a shard of ``shard_episodes``.
The runner that collects the shards is :mod:`gws.app.collection`.

A shard that exists but does not read back as the plan says (damaged, or from another plan) stops the
command with its name; ``repair`` moves it to ``DIR/damaged/`` and collects it again.
"""

from __future__ import annotations

import hashlib
import json
import math
import shutil
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from gws.config import ConfigError, spec
from gws.config.atomic import write_json
from gws.data.records import RecordError, open_record


# --- the ``collect:`` section ----------------------------------------------------------------------------
@dataclass(frozen=True)
class CollectSet:
    """One part of the collection protocol: which objects, how many initial grasps, how many re-grasps."""

    objects: str = spec("train.yaml", doc="object set: a path, or the name of a shipped set")
    only: list[str] = spec([], doc="names of the set's objects to use; empty: all")
    grasps: list[int] = spec([50, 55], length=2, lo=0,
                             doc="initial grasps per object: drawn uniformly in [lo, hi] (lo <= hi)")
    regrasps: list[int] = spec([1, 1], length=2, lo=0,
                               doc="random re-grasps after each initial grasp, in [lo, hi] (lo <= hi)")


@dataclass(frozen=True)
class CollectConfig:
    """gws-collect: the paper's data-collection protocol (docs/method.md#the-dataset) and how it runs."""

    set1: CollectSet = spec(CollectSet())
    set2: CollectSet = spec(CollectSet(only=["metal-cylinder", "plastic-bottle", "rubber-block", "plush-roll",
                                             "jenga-block", "glass-vial", "ceramic-bowl"],
                                       grasps=[80, 100], regrasps=[2, 3]))
    vision_xy_sigma: float = spec(0.01, lo=0.0, hi=0.2, doc="m, noise of the vision grasp's x and y")
    vision_theta_sigma: float = spec(0.3, lo=0.0, hi=3.2, doc="rad, noise of its yaw")
    vision_z_sigma: float = spec(0.015, lo=0.0, hi=0.2, doc="m, noise of its height")
    vision_explore: float = spec(0.25, lo=0.0, hi=1.0, doc="probability of a random mode instead of the footprint's")
    initial: str = spec("vision", choices=("vision", "random"),
                        doc="initial grasps: the depth-image policy (the paper's protocol), or the random policy "
                            "around the object's true position (the closed loop's regime, oracle location)")
    lift_all: bool = spec(True, doc="lift every grasp (the paper's protocol); false: an episode's grasps before "
                                    "its last are let go before the lift, as the tree's loop does (no label)")
    regrasp: str = spec("random", choices=("random", "learned"),
                        doc="re-grasp adjustments: uniform within the ranges (the paper's protocol), or the learned "
                            "policy's (regrasp_checkpoint) on the previous grasp's H, with regrasp_explore")
    regrasp_checkpoint: str = spec("default", doc="with regrasp: learned, the gws-train regrasp folder, or default "
                                                  "(the shipped one); policy.encoder gives its features")
    regrasp_explore: float = spec(0.2, lo=0.0, hi=1.0, doc="with regrasp: learned, the probability of a uniform "
                                                           "random adjustment instead of the policy's")
    frame_scale: int = spec(2, lo=1, hi=64, doc="frames are stored at the camera's resolution divided by this")
    depth: bool = spec(True, doc="store depth frames next to RGB")
    shard_episodes: int = spec(10, lo=1, hi=10_000, doc="episodes (initial grasp + re-grasps) per shard file")
    workers: int = spec(0, lo=0, hi=1024, doc="worker processes; 0: one per core")
    put_away: str = spec("place", choices=("place", "drop"),
                         doc="on the devices, after an episode's last grasp: a held object is carried to a random "
                             "pose inside the box and put down there (place), or let fall from the lift height "
                             "there (drop, as the paper's collection did); the simulator places anew instead")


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


class OutFolderError(CollectError):
    """``--out`` names something that is not a dataset folder (a file, or a foreign folder): bad input."""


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


def sim_object_names(objects: str) -> list[str]:
    """The object names of a simulated object set (a shipped name or a file), checked for spawning."""
    from gws.sim_backend.object_set import load_object_set
    from gws.sim_backend.spawn import check_object_set

    return [o.name for o in check_object_set(load_object_set(objects)).objects]


def _check_set(cfg: Any, cset: CollectSet, where: str,
               names_of: Callable[[str], list[str]] = sim_object_names) -> list[tuple[int, str]]:
    """The (index, name) of the set's objects to collect; :class:`ConfigError` (naming the key and
    ``cfg.source``) for a [lo, hi] with lo > hi or an ``only`` name the object set does not hold: what
    the schema cannot check by itself (it checks each count >= 0). ``names_of(cset.objects)`` lists the
    set's objects (default: the simulator's object set; the real collection reads the lab's object file)."""
    for key in ("grasps", "regrasps"):
        lo, hi = getattr(cset, key)
        if lo > hi:
            raise ConfigError(cfg.source, f"{where}.{key}", getattr(cset, key), "[lo, hi] with lo <= hi",
                              "is not a range")
    names = names_of(cset.objects)
    if not cset.only:
        return list(enumerate(names))
    missing = [n for n in cset.only if n not in names]
    if missing:
        raise ConfigError(cfg.source, f"{where}.only", cset.only, f"names of objects of {cset.objects} "
                          f"({', '.join(names)})", f"names {', '.join(missing)}, which {cset.objects} does not hold")
    return [(names.index(n), n) for n in cset.only]


def make_plan(cfg: Any, seed: int, names_of: Callable[[str], list[str]] = sim_object_names) -> list[ShardPlan]:
    """Every shard of the protocol, in a fixed order, from the config and the seed alone. Raises
    :class:`ConfigError` for a set the schema passed but that cannot be collected (see :func:`_check_set`;
    ``names_of`` goes there)."""
    shards: list[ShardPlan] = []
    per_shard = int(cfg.collect.shard_episodes)
    for set_i, set_name in enumerate(SET_NAMES):
        cset: CollectSet = getattr(cfg.collect, set_name)
        (g_lo, g_hi), (r_lo, r_hi) = cset.grasps, cset.regrasps
        for obj_i, name in _check_set(cfg, cset, f"collect.{set_name}", names_of):
            rng = np.random.default_rng(_seed(seed, set_i, obj_i))
            n = int(rng.integers(g_lo, g_hi + 1))
            eps = [EpisodePlan(k, int(rng.integers(r_lo, r_hi + 1)), _seed(seed, set_i, obj_i, k))
                   for k in range(n)]
            for c in range(math.ceil(n / per_shard)):
                chunk = tuple(eps[c * per_shard:(c + 1) * per_shard])
                shards.append(ShardPlan(f"{set_name}-{obj_i:03d}-{name}-{c:03d}", set_name, cset.objects, obj_i,
                                        name, _seed(seed, set_i, obj_i, 1_000_000 + c), chunk))
    return shards


DIGEST_SECTIONS = ("physics", "workspace", "safety", "grasp", "sim", "collect", "arm", "gripper", "sensors", "camera")
"""The config sections that shape a collection's data; the tree's sections (scan, localization, policy, run)
do not, so changing them leaves a dataset resumable."""


def plan_digest(cfg: Any, seed: int, plan: list[ShardPlan]) -> str:
    """What makes two collections the same dataset: the config sections that shape the data (but for how
    the collection runs: ``collect.workers``, ``collect.put_away``, ``sim.gui``), the seed and the plan."""
    full = asdict(cfg)
    data = {name: full[name] for name in DIGEST_SECTIONS}
    data["collect"].pop("workers", None)
    data["collect"].pop("put_away", None)  # how the robot moves the object between episodes: a resume may change it
    data["sim"].pop("gui", None)
    if data["collect"].get("regrasp") == "random":  # the paper's re-grasps: the digest of the datasets before them
        for key in ("regrasp", "regrasp_checkpoint", "regrasp_explore"):
            data["collect"].pop(key, None)
    text = json.dumps({"config": data, "seed": seed, "plan": [asdict(s) for s in plan]}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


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


def prepare_folder(cfg: Any, out: Path, seed: int, plan: list[ShardPlan], digest: str, *,
                   robot: str | None = None) -> None:
    """Checks that ``out`` is new, empty, or a folder of this plan (and, for a collection on the devices,
    of this ``robot``: a one-line description of its devices), then creates it and writes its manifest.
    :class:`OutFolderError` for a file or a foreign folder, :class:`CollectError` (one line) for a dataset
    of another plan or robot."""
    if out.exists() and not out.is_dir():
        raise OutFolderError(f"--out {out}: is a file: expected a dataset folder (new, empty, or one gws-collect "
                           "made)")
    manifest = _read_manifest(out) if out.is_dir() else None
    if manifest is None and out.is_dir() and any(out.iterdir()):
        raise OutFolderError(f"--out {out}: a folder that is not empty and holds no {MANIFEST}: not a gws-collect "
                           "dataset, nothing touched; expected a new or empty folder, or one gws-collect made")
    if manifest is not None and manifest.get("robot") != robot:
        was, now = manifest.get("robot") or "the simulator", robot or "the simulator"
        raise CollectError(f"{out}: collected on another robot ({was}; this config's: {now}). Use another --out, "
                           "or restore that config.")
    if manifest is not None and manifest.get("plan_digest") != digest:
        raise CollectError(f"{out}: holds a dataset of another plan (seed {manifest.get('seed')}, digest "
                           f"{manifest.get('plan_digest')}; now seed {seed}, digest {digest}): the config or seed "
                           "changed. Use another --out, or restore that config.")
    out.mkdir(parents=True, exist_ok=True)
    for stale in out.glob(".*.part"):
        stale.unlink()
    write_json(out / MANIFEST, {"format": DATASET_FORMAT, "seed": seed, "plan_digest": digest,
                                "shards": len(plan), "interactions": sum(s.interactions for s in plan),
                                **({} if robot is None else {"robot": robot}),
                                "config": yaml.safe_dump(asdict(cfg), sort_keys=False)})


def pending_shards(cfg: Any, out: Path, seed: int, *,
                   repair: bool = False) -> tuple[list[ShardPlan], list[ShardPlan], str, list[str]]:
    """Checks the folder against the plan: the plan, the shards still to collect, the digest, the repaired
    names."""
    plan = make_plan(cfg, seed)
    digest = plan_digest(cfg, seed, plan)
    prepare_folder(cfg, out, seed, plan, digest)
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
