"""The HDF5 record of grasping episodes, written by ``gws-run`` (and by data collection).

One file holds one or more episodes; each file is written whole to a temporary name and renamed into
place, so a crash never leaves a half-written record. Layout (schema version 1)::

    /                           attrs: format="gws-episodes", schema_version, gws_version, created_utc,
                                       config (the YAML of the run's configuration)
    /episodes/<id>/             attrs: id, seed, object_name, object_material, object_set, object_group,
                                       true_pose [x, y, z, yaw] (NaN when unknown, e.g. on the robot),
                                       outcome ("success" | "failure" | "safe_stop" | "collected"),
                                       success (of the episode's last grasp), fault, collection
                                       ("set1" | "set2" for gws-collect, else ""),
                                       estimate [x, y], localization_error (m, vs the object's
                                       position when localization ended; NaN when unknown),
                                       n_trials, sim_time_s, wall_time_s
        probes/                 start (K, 2), end (K, 2), z (K,), contact (K, 2) (NaN = free scan),
                                finger (K,) "A" | "B" | "C" that felt the contact ("" = none),
                                path (M, 2) fingertip path of all scans, path_index (K + 1,) into it
        beliefs/                particles (K, N, 2) float32, estimate (K, 2), spread (K,)  (after scan k)
        interactions/<j>/       attrs: kind ("initial" | "regrasp"), pose [x, y, z, theta], mode,
                                       mode_index (in GRASP_MODES: pinch 0, normal 1, wide 2),
                                       adjustment [dx, dy, dz, dtheta] (NaN for an initial
                                       grasp), success, p_stable (NaN when not judged), events (JSON
                                       name -> time in s), object_pose [x, y, z, yaw] when it began
                                       (NaN when unknown); truth_touched_before_lift (1.0 / 0.0,
                                       NaN when unknown) and truth_peak_static_force (N, NaN when
                                       unknown): the simulator's truth, see below; decision (JSON,
                                       gws-run only): the closed loop's trace of the trial, what was
                                       decided and why (p, the adjustment, the height by touch, the
                                       belief before and after the grasp and the choice of the belief
                                       re-grasp)
                                t (T,) s, haptics (T, 12) float32 N (A_F, A_Fx, A_Fy, A_Fz, B_..., C_...),
                                controls (T, 4) float32 (mode index, finger A, B, C positions 0-255)
            frames/<event>/     rgb (H, W, 3) uint8, depth (H, W) float32 m, intrinsics (3, 3) and
                                camera_to_world (4, 4) (OpenCV axes) of the camera   (optional)

Arrays are chunked and gzip-compressed. Nothing is pickled.

The ``truth_*`` attributes are simulator truth recorded by the labeller (``gws-collect``, the ``gws-run``
record path) for the dataset's own checks; no decision reads them. ``truth_touched_before_lift``: whether
any gripper link touched the object between the approach event and the lift event
(:mod:`gws.sim_backend.truth_monitor`); ``truth_peak_static_force``: the largest force a guarded move of the
arm put on the table or the box walls during the interaction. They came after schema version 1 was fixed
and do not change it: a file written without them (or a real-robot record, where nothing knows them) reads
as unknown, NaN, and :class:`InteractionEntry` holds None.
"""

from __future__ import annotations

import json
import time
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np

import gws
from gws.config.atomic import replacing
from gws.models.window import rate_from_times

FORMAT = "gws-episodes"
SCHEMA_VERSION = 1
_COMPRESS = {"compression": "gzip", "compression_opts": 4, "shuffle": True}


class RecordError(ValueError):
    """A record file is missing, damaged, or of another schema version. The message names the file."""


@dataclass
class InteractionEntry:
    """One grasp interaction as recorded: the grasp, its haptics and controls, its label."""

    kind: str
    pose: Sequence[float]
    mode: str
    mode_index: int
    t: np.ndarray
    haptics: np.ndarray
    controls: np.ndarray
    success: bool
    events: Mapping[str, float] = field(default_factory=dict)
    adjustment: Sequence[float] | None = None
    p_stable: float | None = None
    frames: Mapping[str, Mapping[str, np.ndarray]] = field(default_factory=dict)
    object_pose: Sequence[float] | None = None
    """The object's true pose [x, y, z, yaw] when the interaction began (simulation; NaN when unknown)."""
    rate_hz: float | None = None
    """The sensors' sample rate (``robot.sensors.rate_hz``); None: inferred from ``t`` when written (NaN with
    fewer than two samples)."""
    lifted: bool = True
    """False for a grasp the closed loop let go before lifting (gws-run): its ``success`` is no label.
    Written as the attribute ``lifted`` only when False (collected data is always lifted)."""
    truth_touched_before_lift: bool | None = None
    """Simulator truth (labeller only): a gripper link touched the object between approach and lift; None:
    unknown (written as NaN)."""
    truth_peak_static_force: float | None = None
    """Simulator truth (labeller only): N, the largest force a guarded move put on the table or walls during
    the interaction; None or NaN: unknown."""
    decision: Mapping[str, Any] = field(default_factory=dict)
    """The closed loop's trace entry of this trial (``gws-run``): what was decided and why. Written as the
    JSON attribute ``decision`` only when not empty (collected data has none)."""


@dataclass
class EpisodeEntry:
    """One episode: scans, beliefs, every interaction and the outcome."""

    id: str
    seed: int
    outcome: str
    success: bool
    interactions: list[InteractionEntry]
    probes: list[Mapping[str, Any]] = field(default_factory=list)
    beliefs: list[Any] = field(default_factory=list)
    object_name: str = ""
    object_material: str = ""
    object_set: str = ""
    object_group: str = ""
    true_pose: Sequence[float] | None = None
    estimate: Sequence[float] | None = None
    localization_error: float | None = None
    fault: str = ""
    sim_time_s: float = float("nan")
    wall_time_s: float = float("nan")
    collection: str = ""


def _nan_or(values: Sequence[float] | None, n: int) -> np.ndarray:
    return np.full(n, np.nan) if values is None else np.asarray(values, dtype=np.float64).reshape(n)


def _array(group: h5py.Group, name: str, data: np.ndarray) -> None:
    data = np.asarray(data)
    if data.size == 0:
        group.create_dataset(name, data=data)
    else:
        group.create_dataset(name, data=data, chunks=True, **_COMPRESS)


def _rate_of(it: InteractionEntry) -> float:
    if it.rate_hz is not None:
        return float(it.rate_hz)
    rate = rate_from_times(np.asarray(it.t))
    return float("nan") if rate is None else rate


def _truth_flag(value: bool | float | None) -> float:
    """A truth flag as the attribute holds it: 1.0, 0.0, or NaN for unknown (None or NaN)."""
    if value is None or (isinstance(value, float) and not np.isfinite(value)):
        return float("nan")
    return 1.0 if bool(value) else 0.0


TRUTH_FIELDS = ("truth_touched_before_lift", "truth_peak_static_force")
"""The simulator-truth attributes of an interaction; a file without them reads them as NaN (unknown)."""


def truth_values(attrs: Mapping[str, Any]) -> dict[str, float]:
    """The :data:`TRUTH_FIELDS` of an interaction's attributes as floats, NaN where absent (older files)."""
    out = {}
    for name in TRUTH_FIELDS:
        v = attrs.get(name)
        out[name] = float("nan") if v is None else float(np.asarray(v, np.float64))
    return out


def interaction_rate(group: h5py.Group, t: np.ndarray | None = None) -> float | None:
    """The sample rate of a recorded interaction: its ``rate_hz`` attribute, or for files written before
    it (or without a finite one), the median step of its ``t`` (given, when the caller has read it already);
    None when neither says."""
    rate = group.attrs.get("rate_hz")
    if rate is not None and np.isfinite(rate) and float(rate) > 0:
        return float(rate)
    return rate_from_times(group["t"][()] if t is None else t)


def _plain(value: Any) -> Any:
    """``value`` with numpy scalars and arrays, tuples and other sequences as JSON's own types."""
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, str | int | float | bool) or value is None:
        return value
    return str(value)


def _write_interaction(group: h5py.Group, it: InteractionEntry) -> None:
    group.attrs.update({
        "kind": it.kind, "pose": _nan_or(it.pose, 4), "mode": it.mode, "mode_index": int(it.mode_index),
        "adjustment": _nan_or(it.adjustment, 4), "success": bool(it.success),
        "p_stable": np.nan if it.p_stable is None else float(it.p_stable),
        "events": json.dumps({k: float(v) for k, v in it.events.items()}),
        "object_pose": _nan_or(it.object_pose, 4), "rate_hz": _rate_of(it),
        "truth_touched_before_lift": _truth_flag(it.truth_touched_before_lift),
        "truth_peak_static_force": (np.nan if it.truth_peak_static_force is None
                                    else float(it.truth_peak_static_force)),
    })
    if not it.lifted:
        group.attrs["lifted"] = False
    if it.decision:
        group.attrs["decision"] = json.dumps(_plain(it.decision))
    _array(group, "t", np.asarray(it.t, np.float64))
    _array(group, "haptics", np.asarray(it.haptics, np.float32).reshape(-1, 12))
    _array(group, "controls", np.asarray(it.controls, np.float32).reshape(-1, 4))
    for event, images in it.frames.items():
        fg = group.create_group(f"frames/{event}")
        for name, img in images.items():
            _array(fg, name, img)


def _write_episode(group: h5py.Group, ep: EpisodeEntry) -> None:
    group.attrs.update({
        "id": ep.id, "seed": int(ep.seed), "object_name": ep.object_name,
        "object_material": ep.object_material, "object_set": ep.object_set, "object_group": ep.object_group,
        "true_pose": _nan_or(ep.true_pose, 4), "outcome": ep.outcome, "success": bool(ep.success),
        "fault": ep.fault, "estimate": _nan_or(ep.estimate, 2),
        "localization_error": np.nan if ep.localization_error is None else float(ep.localization_error),
        "n_trials": len(ep.interactions), "sim_time_s": float(ep.sim_time_s),
        "wall_time_s": float(ep.wall_time_s), "collection": ep.collection,
    })
    pg = group.create_group("probes")
    k = len(ep.probes)
    pg.create_dataset("start", data=np.array([p["start"] for p in ep.probes], np.float64).reshape(k, 2))
    pg.create_dataset("end", data=np.array([p["end"] for p in ep.probes], np.float64).reshape(k, 2))
    pg.create_dataset("z", data=np.array([p.get("z", np.nan) for p in ep.probes], np.float64))
    contact = [p["contact"] if p["contact"] is not None else (np.nan, np.nan) for p in ep.probes]
    pg.create_dataset("contact", data=np.array(contact, np.float64).reshape(k, 2))
    pg.create_dataset("finger", data=np.array([p.get("finger", "") for p in ep.probes], dtype="S1"))
    paths = [np.asarray(p.get("path", np.empty((0, 2))), np.float32).reshape(-1, 2) for p in ep.probes]
    _array(pg, "path", np.concatenate(paths) if paths else np.empty((0, 2), np.float32))
    pg.create_dataset("path_index", data=np.cumsum([0] + [len(p) for p in paths]).astype(np.int64))
    bg = group.create_group("beliefs")
    if ep.beliefs:
        _array(bg, "particles", np.stack([np.asarray(b.particles, np.float32) for b in ep.beliefs]))
        bg.create_dataset("estimate", data=np.array([b.estimate for b in ep.beliefs], np.float64))
        bg.create_dataset("spread", data=np.array([b.spread for b in ep.beliefs], np.float64))
    ig = group.create_group("interactions")
    for j, it in enumerate(ep.interactions):
        _write_interaction(ig.create_group(f"{j:02d}"), it)


def write_episodes(path: str | Path, episodes: Sequence[EpisodeEntry], config_yaml: str = "",
                   attrs: Mapping[str, Any] | None = None) -> Path:
    """Writes ``episodes`` to the HDF5 file ``path`` atomically (temporary file, then rename); ``attrs``
    are extra root attributes (a dataset shard's id and plan, for example)."""
    path = Path(path)
    # libver="latest": compact groups and v2 chunk indexes, 2.3x smaller for many small arrays (HDF5 1.10+)
    with replacing(path) as tmp, h5py.File(tmp, "w", libver="latest") as f:
        f.attrs.update({"format": FORMAT, "schema_version": SCHEMA_VERSION,
                        "gws_version": gws.__version__, "config": config_yaml,
                        "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())})
        f.attrs.update(dict(attrs or {}))
        eg = f.create_group("episodes")
        for ep in episodes:
            _write_episode(eg.create_group(ep.id), ep)
    return path


def open_record(path: str | Path) -> h5py.File:
    """Opens a record file read-only, checking its format and schema version."""
    path = Path(path)
    try:
        f = h5py.File(path, "r")
    except FileNotFoundError:
        raise RecordError(f"{path}: no such record file") from None
    except OSError as e:
        raise RecordError(f"{path}: not a readable HDF5 file ({e})") from e
    fmt, version = f.attrs.get("format"), f.attrs.get("schema_version")
    version = version.item() if isinstance(version, np.generic) else version
    if fmt != FORMAT:
        f.close()
        raise RecordError(f"{path}: format is {fmt!r}, expected {FORMAT!r}")
    if version != SCHEMA_VERSION:
        f.close()
        raise RecordError(f"{path}: schema_version is {version!r}, this gws reads version {SCHEMA_VERSION}")
    if not isinstance(f.get("episodes"), h5py.Group):
        f.close()
        raise RecordError(f"{path}: field episodes is missing: expected a record of schema version {SCHEMA_VERSION} "
                          "as gws writes it")
    return f


EPISODE_FIELDS = ("@object_name", "@object_material", "interactions")
"""What every reader needs of an episode group (``@`` an attribute, else a member)."""
INTERACTION_FIELDS = ("@kind", "@pose", "@mode", "@mode_index", "@adjustment", "@success", "@events", "t", "haptics",
                      "controls")
"""What every reader needs of an interaction group."""


def check_fields(node: h5py.Group, fields: Sequence[str], path: str | Path, where: str) -> h5py.Group:
    """``node``, checked to hold ``fields`` (``@name`` an attribute, else a member); a :class:`RecordError`
    naming the file, ``where`` and the first missing field otherwise."""
    for name in fields:
        present = name[1:] in node.attrs if name.startswith("@") else name in node
        if not present:
            kind = "attribute" if name.startswith("@") else "field"
            raise RecordError(f"{path}: {where}: {kind} {name.lstrip('@')} is missing: expected a record of schema "
                              f"version {SCHEMA_VERSION} as gws writes it")
    return node


def episode_group(f: h5py.File, eid: str, path: str | Path, fields: Sequence[str] = EPISODE_FIELDS) -> h5py.Group:
    """The group of episode ``eid`` of the open record ``f`` (the file ``path``), checked to hold ``fields``."""
    return check_fields(f["episodes"][eid], fields, path, f"episode {eid}")


def interaction_group(episode: h5py.Group, j: str, path: str | Path) -> h5py.Group:
    """Interaction ``j`` of an episode group, checked (:data:`INTERACTION_FIELDS`)."""
    eid = episode.name.rsplit("/", 1)[-1]
    return check_fields(episode["interactions"][j], INTERACTION_FIELDS, path, f"episode {eid} interaction {j}")


def _attrs(node: h5py.HLObject) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in node.attrs.items():
        out[k] = v.item() if isinstance(v, np.generic) else v
    return out


def read_episodes(path: str | Path) -> Iterator[dict[str, Any]]:
    """Yields each episode of a record file as plain dicts and numpy arrays."""
    with open_record(path) as f:
        for eid in f["episodes"]:
            g = episode_group(f, eid, path, (*EPISODE_FIELDS, "probes", "beliefs"))
            ep = _attrs(g)
            ep["probes"] = {k: g["probes"][k][()] for k in g["probes"]}
            ep["beliefs"] = {k: g["beliefs"][k][()] for k in g["beliefs"]}
            its = []
            for j in sorted(g["interactions"]):
                ig = interaction_group(g, j, path)
                it = _attrs(ig)
                it["events"] = json.loads(it["events"])
                if "decision" in it:
                    it["decision"] = json.loads(it["decision"])
                it.update(truth_values(it))
                for k in ("t", "haptics", "controls"):
                    it[k] = ig[k][()]
                it["frames"] = {e: {n: ig["frames"][e][n][()] for n in ig["frames"][e]}
                                for e in ig.get("frames", {})}
                its.append(it)
            ep["interactions"] = its
            yield ep
