"""The live 3-D view of an episode, and the replay of a recorded run, with rerun (the optional extra ``viz``).

``gws-run --view rerun`` streams what the tree sees as it runs: the box, the belief (the particles coloured
by weight, the estimate and its footprint ellipse), each probe line with its outcome, the fingertip forces
(arrows at the hand and the 12 channels as time series), every grasp tried with its bins and p, the
camera's frames when the robot has one, and the tree's status as text; in simulation also the object's
true pose, as a separate entity under ``world/truth`` (evaluation and display only: the view reads it
after the tick, outside every decision, and nothing reads it back). ``--save FILE.rrd`` writes the
recording instead of spawning a viewer. ``gws-data replay RUN_DIR`` turns a run record (``episodes.h5``)
into the same entities (docs/view.md lists them).

Everything is read from the blackboard, the HAL (``sensors.latest()``, ``arm.pose()``) and the run record,
so the real robot streams the same view. The cost stays small at the tree's 100 Hz: per tick the view
copies one tactile sample into a buffer; every :data:`FLUSH_S` of wall-clock time it sends the buffered
channels as columns (every tick's sample is kept) and the hand's arrows, and re-sends the belief, probes,
grasps, frames and tree text only when they changed (``bench/bench_view.py`` measures it).

rerun is imported only here, only when a view is asked for. Its usage analytics stay off: the SDK sends
none unless the application enables them (gws does not), ``FORCE_RERUN_ANALYTICS`` is removed from this
process' environment before the import, and a spawned viewer reads rerun's own switch (the
``analytics.json`` that ``rerun analytics disable`` writes) set off, from a config folder of this process
unless the user's own already says off (docs/view.md, "No network").

It is one module of about 600 lines on purpose: the live view and the replay draw the same entities with the
same ``log_*`` functions, and rerun stays imported in this one place only.
"""

from __future__ import annotations

import contextlib
import io
import math
import os
import sys
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import py_trees
from py_trees.common import Status

from gws.app.display import feedback, rich_tree
from gws.behaviors.base import NAMESPACE
from gws.behaviors.trace import trace_line

VIEWS = ("rerun",)
INSTALL = "pip install 'gws[viz]'"
APPLICATION_ID = "gws"
FLUSH_S = 0.2
"""Wall-clock seconds between two sends of the buffered tactile channels, the hand, the belief and the tree
text: five refreshes a second, whatever the tick rate (on the robot at 100 Hz, every 20th tick; a simulation
running ten times faster than real time sends 200 ticks at once). Every tick's sample is kept."""
FORCE_SCALE = 0.01
"""m of arrow per newton of fingertip force."""
FINGERS = ("A", "B", "C")
COMPONENTS = ("F", "Fx", "Fy", "Fz")
"""The four channels of a finger, in the order of a sample's values (12: A's four, B's, C's)."""
SCAN_SLOT_S = 1.0
"""Replay: seconds of the ``time`` timeline between two recorded scans (a record keeps no scan times)."""

_LOW, _HIGH = np.array([40, 60, 190], float), np.array([250, 220, 40], float)  # low weight blue, high yellow
_OUTCOME = {"contact": (220, 40, 40), "free": (150, 150, 150)}
_TRUTH = (255, 170, 0)
_ESTIMATE = (40, 180, 70)


class ViewError(Exception):
    """The view cannot be opened (rerun missing, a --save path not writable): one line for the command."""


# --- rerun, without analytics -------------------------------------------------------------------------------
def load_rerun() -> Any:
    """The ``rerun`` module, imported with its analytics kept off; :class:`ViewError` naming the extra to
    install when it is missing."""
    os.environ.pop("FORCE_RERUN_ANALYTICS", None)
    try:
        import rerun
    except ImportError:
        raise ViewError(f"--view rerun needs the optional dependency rerun-sdk: {INSTALL}") from None
    return rerun


def user_analytics_config() -> Path:
    """Where rerun keeps the user's analytics switch on Linux (``rerun analytics disable`` writes it)."""
    base = os.environ.get("XDG_CONFIG_HOME") or str(Path.home() / ".config")
    return Path(base) / "rerun" / "analytics.json"


def analytics_disabled(path: Path) -> bool:
    """True when the rerun analytics config at ``path`` says ``analytics_enabled: false``."""
    import json

    try:
        return json.loads(path.read_text()).get("analytics_enabled") is False
    except (OSError, ValueError, AttributeError):
        return False


def private_analytics_config() -> Path:
    """A config folder of this process for a spawned viewer, holding rerun's analytics switch set off (the
    file ``rerun analytics disable`` writes, in rerun 0.47's format)."""
    import json
    import tempfile
    import uuid

    home = Path(tempfile.mkdtemp(prefix="gws-rerun-"))
    config = home / "config" / "rerun" / "analytics.json"
    config.parent.mkdir(parents=True)
    config.write_text(json.dumps({"analytics_enabled": False, "analytics_id": uuid.uuid4().hex, "metadata": {},
                                  "config_file_path": str(config),
                                  "data_dir_path": str(home / "data" / "rerun" / "analytics")}))
    return home / "config"


@contextlib.contextmanager
def _viewer_env() -> Iterator[None]:
    """The environment a viewer spawned inside inherits: unless the user's own rerun config already turns
    analytics off, ``XDG_CONFIG_HOME`` points at :func:`private_analytics_config` (off). Restored after."""
    if analytics_disabled(user_analytics_config()):
        yield
        return
    old = os.environ.get("XDG_CONFIG_HOME")
    os.environ["XDG_CONFIG_HOME"] = str(private_analytics_config())
    try:
        yield
    finally:
        if old is None:
            os.environ.pop("XDG_CONFIG_HOME", None)
        else:
            os.environ["XDG_CONFIG_HOME"] = old


def _has_display() -> bool:
    return not sys.platform.startswith("linux") or bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def open_recording(save: str | Path | None = None, name: str = "gws-run", *, into: str | Path | None = None) -> Any:
    """A rerun recording stream: into the file ``save`` (``.rrd``; written at ``into`` when given, for a
    caller that renames it into place), or to a viewer spawned on this machine."""
    rr = load_rerun()
    if save is not None:
        save = Path(save)
        if save.suffix != ".rrd":
            raise ViewError(f"--save {save}: expected a file name ending in .rrd")
        if not save.parent.is_dir() or not os.access(save.parent, os.W_OK):
            raise ViewError(f"--save {save}: folder {save.parent} does not exist or is not writable")
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=None, send_properties=False)
    if save is None and not _has_display():
        raise ViewError("--view rerun: no display to open the viewer on (DISPLAY and WAYLAND_DISPLAY are unset): "
                        "write the recording with --save FILE.rrd and open it with `rerun FILE.rrd` where there is one")
    if save is not None:
        rec.save(str(into or save))
    else:
        try:
            with _viewer_env():
                rec.spawn(connect=True)
        except Exception as e:  # the viewer binary missing or failing: rerun raises plain errors
            raise ViewError(f"--view rerun: cannot start the rerun viewer ({e}); "
                            f"write a file instead with --save FILE.rrd") from None
    rec.send_recording_name(name)
    return Recording(rec)


def close_recording(rec: Any) -> None:
    """Flushes the recording and closes its sinks (a saved file gets its footer)."""
    rec.flush()
    rec.disconnect()


# --- what is drawn: one function per entity, shared by the live view and the replay ------------------------
def weight_colors(weights: np.ndarray) -> np.ndarray:
    """(n, 3) uint8: blue for the lowest weight, yellow for the highest (uniform weights are all blue)."""
    w = np.asarray(weights, np.float64)
    span = float(w.max() - w.min()) if w.size else 0.0
    u = (w - w.min()) / span if span > 0 else np.zeros_like(w)
    return (_LOW + u[:, None] * (_HIGH - _LOW)).astype(np.uint8)


def ellipse(center: Sequence[float], a: float, b: float, yaw: float, z: float, n: int = 48) -> np.ndarray:
    t = np.linspace(0.0, 2 * math.pi, n + 1)
    c, s = math.cos(yaw), math.sin(yaw)
    x, y = a * np.cos(t), b * np.sin(t)
    return np.stack([center[0] + c * x - s * y, center[1] + s * x + c * y, np.full_like(t, z)], axis=1)


def log_scene(rec: Any, workspace: Any) -> None:
    """The table and the packaging box (static)."""
    import rerun as rr

    cx, cy = workspace.center
    sx, sy = workspace.size
    z0, h = float(workspace.table_height), float(workspace.wall_height)
    rec.log("world/box", rr.Boxes3D(centers=[(cx, cy, z0 + h / 2)], half_sizes=[(sx / 2, sy / 2, h / 2)],
                                    colors=[(160, 120, 80)], labels=["box"]), static=True)
    rec.log("world/table", rr.Boxes3D(centers=[(cx, cy, z0 - 0.0025)], half_sizes=[(0.7, 0.6, 0.0025)],
                                      colors=[(90, 90, 90)]), static=True)


def log_truth(rec: Any, pose: Sequence[float], radius: float | None, height: float | None, z_floor: float) -> None:
    """The object where the simulator has it (x, y, z, yaw): display and evaluation only."""
    import rerun as rr

    x, y, z, yaw = (float(v) for v in pose)
    rec.log("world/truth/object", rr.Points3D([(x, y, z)], radii=[0.006], colors=[_TRUTH],
                                              labels=["object: simulator truth (no decision sees it)"]))
    r = radius if radius and np.isfinite(radius) else 0.03
    strips = [ellipse((x, y), r, r, yaw, z_floor + 0.001)]
    if height and np.isfinite(height):
        strips.append(ellipse((x, y), r, r, yaw, z_floor + float(height)))
    strips.append(np.array([(x, y, z), (x + r * math.cos(yaw), y + r * math.sin(yaw), z)]))
    rec.log("world/truth/outline", rr.LineStrips3D(strips, colors=[_TRUTH], radii=[0.001]))


def log_belief(rec: Any, particles: np.ndarray, weights: np.ndarray, z: float) -> None:
    import rerun as rr

    pts = np.asarray(particles, np.float32).reshape(-1, 2)
    xyz = np.column_stack([pts, np.full(len(pts), z, np.float32)])
    rec.log("world/belief/particles", rr.Points3D(xyz, radii=[0.0015], colors=weight_colors(weights)))


def log_estimate(rec: Any, estimate: Sequence[float], spread: float | None,
                 footprint: Sequence[float] | None, z: float) -> None:
    """The estimate, and its footprint ellipse (a, b, yaw) or, without one, the spread as a circle."""
    import rerun as rr

    ex, ey = float(estimate[0]), float(estimate[1])
    if footprint is not None:
        a, b, yaw = (float(v) for v in footprint)
        label = f"estimate ({ex:.3f}, {ey:.3f}), footprint {100 * a:.1f} x {100 * b:.1f} cm"
    else:
        a = b = float(spread or 0.0)
        yaw = 0.0
        label = f"estimate ({ex:.3f}, {ey:.3f}) ± {100 * a:.1f} cm"
    rec.log("world/belief/estimate", rr.Points3D([(ex, ey, z)], radii=[0.005], colors=[_ESTIMATE], labels=[label]))
    if a > 0:
        rec.log("world/belief/footprint", rr.LineStrips3D([ellipse((ex, ey), a, b, yaw, z)], colors=[_ESTIMATE],
                                                          radii=[0.0012]))


def probe_outcome(contact: Sequence[float] | None) -> str:
    return "contact" if contact is not None and np.all(np.isfinite(contact)) else "free"


def log_probe(rec: Any, k: int, start: Sequence[float], end: Sequence[float], contact: Sequence[float] | None,
              finger: str, z: float) -> None:
    """Scan ``k`` (0-based): the swept line and, for a contact, the point and the finger that felt it."""
    import rerun as rr

    outcome = probe_outcome(contact)
    stop = contact if outcome == "contact" else end
    label = f"scan {k + 1}: {outcome}" + (f" (finger {finger})" if outcome == "contact" and finger else "")
    color = _OUTCOME[outcome]
    rec.log(f"world/probes/{k:02d}", rr.LineStrips3D([[(start[0], start[1], z), (stop[0], stop[1], z)]],
                                                     colors=[color], radii=[0.0015], labels=[label]))
    if outcome == "contact":
        rec.log(f"world/probes/{k:02d}/contact", rr.Points3D([(contact[0], contact[1], z)], radii=[0.004],
                                                             colors=[color]))


def grasp_label(entry: Mapping[str, Any]) -> str:
    return trace_line(dict(entry)).replace(" bins None", "")


def log_grasp(rec: Any, j: int, pose: Sequence[float], entry: Mapping[str, Any], half_width: float = 0.05) -> None:
    """Trial ``j`` (0-based): the grasp pose as a bar along the closing direction, labelled with the trace
    line (mode, adjustment and bins, p, the decision, held or dropped)."""
    import rerun as rr

    x, y, z, theta = (float(v) for v in pose[:4])
    dx, dy = half_width * math.cos(theta), half_width * math.sin(theta)
    held = entry.get("held")
    color = (60, 200, 90) if held else ((220, 60, 60) if held is False else (90, 140, 230))
    rec.log(f"world/grasps/{j:02d}", rr.LineStrips3D([[(x - dx, y - dy, z), (x + dx, y + dy, z)]], colors=[color],
                                                     radii=[0.003], labels=[grasp_label(entry)]))


def log_forces(rec: Any, values: np.ndarray, palm: Sequence[float] | None) -> None:
    """Arrows of the three fingertip forces (Fx, Fy, Fz, each in its fingertip's frame) drawn from beside the
    palm, one finger beside the other."""
    import rerun as rr

    if palm is None:
        return
    v = np.asarray(values, np.float32).reshape(3, 4)
    x, y, z = (float(c) for c in palm[:3])
    origins = [(x, y + 0.03 * (i - 1), z) for i in range(3)]
    rec.log("world/hand/forces", rr.Arrows3D(origins=origins, vectors=v[:, 1:] * FORCE_SCALE, labels=list(FINGERS),
                                             colors=[(230, 80, 80), (80, 200, 80), (80, 120, 230)]))


def log_channel_names(rec: Any) -> None:
    """The names of the series under ``haptics/<finger>`` (static): F, Fx, Fy, Fz."""
    import rerun as rr

    for f in FINGERS:
        rec.log(f"haptics/{f}", rr.SeriesLines(names=list(COMPONENTS)), static=True)


def send_haptics(rec: Any, t: np.ndarray, values: np.ndarray, offset: float = 0.0) -> None:
    """The 12 channels (``values`` (T, 12)) as time series at times ``t + offset`` on ``time``: one entity
    per finger (``haptics/A`` ...), four series each (F, Fx, Fy, Fz)."""
    import rerun as rr

    if len(t) == 0:
        return
    times = rr.TimeColumn("time", duration=np.asarray(t, np.float64) + offset)
    vals = np.asarray(values, np.float64).reshape(len(t), 12)
    for i, f in enumerate(FINGERS):
        cols = rr.Scalars.columns(scalars=vals[:, 4 * i:4 * i + 4]).partition([4] * len(t))
        rec.send_columns(f"haptics/{f}", indexes=[times], columns=cols)


def log_frames(rec: Any, frames: Mapping[str, Mapping[str, np.ndarray]]) -> None:
    """The camera's RGB-D at the interaction's events (``frames[event]["rgb" | "depth"]``)."""
    import rerun as rr

    for event, images in frames.items():
        if "rgb" in images:
            rec.log(f"camera/{event}/rgb", rr.Image(np.asarray(images["rgb"])))
        if "depth" in images:
            rec.log(f"camera/{event}/depth", rr.DepthImage(np.asarray(images["depth"], np.float32), meter=1.0))


def tree_text(root: py_trees.behaviour.Behaviour) -> str:
    """The tree as the terminal shows it, as plain text."""
    from rich.console import Console

    buf = io.StringIO()
    Console(file=buf, width=110, color_system=None, force_terminal=False).print(rich_tree(root))
    return buf.getvalue()


CLEARED = ("world/probes", "world/grasps", "world/belief", "world/hand", "world/truth", "camera")
"""What belongs to one episode: cleared from the view when the next one begins."""


class Recording:
    """A rerun ``RecordingStream`` that remembers the episode's entities (under :data:`CLEARED`), so that
    :meth:`clear_episode` can clear each one (rerun deprecates recursive clears)."""

    def __init__(self, stream: Any) -> None:
        self.stream = stream
        self.paths: set[str] = set()

    def __getattr__(self, name: str) -> Any:
        return getattr(self.stream, name)

    def log(self, path: str, entity: Any, *, static: bool = False) -> None:
        if not static and path.startswith(CLEARED):
            self.paths.add(path)
        self.stream.log(path, entity, static=static)

    def clear_episode(self) -> None:
        import rerun as rr

        for path in sorted(self.paths):
            self.stream.log(path, rr.Clear(recursive=False))
        self.paths.clear()


def clear_episode(rec: Any) -> None:
    """Removes the previous episode's probes, grasps, belief, hand, frames and truth from the view."""
    if isinstance(rec, Recording):
        rec.clear_episode()


# --- the live view ------------------------------------------------------------------------------------------
def _bb(key: str) -> Any:
    full = f"{NAMESPACE}/{key}"
    bb = py_trees.blackboard.Blackboard
    return bb.get(full) if bb.exists(full) else None


class LiveView:
    """Streams episodes of ``gws-run`` to a rerun recording ``rec`` (see the module).

    ``begin_episode`` once the tree is set up, ``tick`` after every tick, ``end_episode`` after the last.
    ``truth`` (simulation only) returns the object's (x, y, z, yaw) and its footprint radius and height, or
    None; it is called after the tick, never inside a decision."""

    def __init__(self, rec: Any, workspace: Any, period_s: float = FLUSH_S) -> None:
        self.rec, self.workspace, self.period_s = rec, workspace, float(period_s)
        self.z_floor = float(workspace.table_height)
        self.t0: float | None = None
        log_scene(rec, workspace)
        log_channel_names(rec)

    def close(self) -> None:
        close_recording(self.rec)

    def begin_episode(self, index: int, root: py_trees.behaviour.Behaviour, robot: Any, t: float,
                      truth: Callable[[], tuple[Sequence[float], float | None, float | None] | None] | None = None,
                      ) -> None:
        self.root, self.robot, self.truth = root, robot, truth
        self.t0 = t if self.t0 is None else self.t0
        self.index, self.ticks, self._sent = index, 0, time.monotonic()
        self._seen: dict[str, Any] = {"belief": None, "probes": 0, "trace": [], "records": 0, "tree": None}
        self._t: list[float] = []
        self._v: list[np.ndarray] = []
        self._time(t)
        self.rec.set_time("episode", sequence=index)
        clear_episode(self.rec)
        self.rec.log("episode", _text_log(f"episode {index} begins"))

    def _time(self, t: float) -> None:
        self.rec.set_time("time", duration=t - (self.t0 or 0.0))

    def tick(self, t: float) -> None:
        self.ticks += 1
        sample = self._sample()
        if sample is not None:
            self._t.append(t - (self.t0 or 0.0))
            self._v.append(sample)
        now = time.monotonic()
        if now - self._sent >= self.period_s or self.root.status is not Status.RUNNING:
            self._sent = now
            self._flush(t)

    def end_episode(self, t: float) -> None:
        self._flush(t)
        outcome = _bb("success")
        self.rec.log("episode", _text_log(f"episode {self.index} ends: {self.root.status.value}"
                                          + ("" if outcome is None else f", object held: {bool(outcome)}")))

    def _sample(self) -> np.ndarray | None:
        try:
            return np.asarray(self.robot.sensors.latest().values, np.float32)
        except Exception:  # a device not connected (or failing): the view shows nothing rather than stopping
            return None

    def _flush(self, t: float) -> None:
        rec = self.rec
        self._time(t)
        if self._t:
            send_haptics(rec, np.asarray(self._t), np.stack(self._v))
            palm = None
            with contextlib.suppress(Exception):
                p = self.robot.arm.pose()
                palm = (p.x, p.y, p.z)
            log_forces(rec, self._v[-1], palm)
            self._t, self._v = [], []
        self._belief()
        self._probes()
        self._grasps()
        if self.truth is not None:
            got = self.truth()
            if got is not None:
                pose = np.round(np.asarray(got[0], np.float64), 3)  # re-sent when it moved 1 mm (or 1 mrad)
                if self._seen.get("truth") is None or not np.array_equal(pose, self._seen["truth"]):
                    self._seen["truth"] = pose
                    log_truth(rec, got[0], got[1], got[2], self.z_floor)
        signature = tuple((n.status, feedback(n)) for n in self.root.iterate())
        if signature != self._seen["tree"]:
            self._seen["tree"] = signature
            rec.log("tree", _text_document(tree_text(self.root)))

    def _belief(self) -> None:
        pf, probes = _bb("belief"), _bb("probes") or []
        footprint, estimate = _bb("footprint"), _bb("estimate")
        key = (id(pf), len(probes), footprint is None, None if estimate is None else tuple(estimate))
        if key == self._seen["belief"]:
            return
        self._seen["belief"] = key
        if pf is not None:
            log_belief(self.rec, pf.particles, pf.weights, self.z_floor)
        if estimate is not None:
            log_estimate(self.rec, estimate, _bb("spread"), footprint, self.z_floor + 0.002)

    def _probes(self) -> None:
        probes = _bb("probes") or []
        for k in range(self._seen["probes"], len(probes)):
            p = probes[k]
            z = p.get("z")
            z = self.z_floor + 0.01 if z is None or not np.isfinite(z) else float(z)
            log_probe(self.rec, k, p["start"], p["end"], p["contact"], p.get("finger", ""), z)
        self._seen["probes"] = len(probes)

    def _grasps(self) -> None:
        trace = _bb("trace") or []
        for j, entry in enumerate(trace):
            if j < len(self._seen["trace"]) and self._seen["trace"][j] == entry:
                continue
            if entry.get("grasp") is not None:
                log_grasp(self.rec, j, entry["grasp"], entry)
        self._seen["trace"] = [dict(e) for e in trace]
        records = _bb("records") or []
        for record in records[self._seen["records"]:]:
            frames = getattr(record, "frames", None)
            if frames:
                log_frames(self.rec, frames)
        self._seen["records"] = len(records)


def sim_truth(session: Any) -> Callable[[], tuple[Sequence[float], float | None, float | None] | None] | None:
    """For :class:`LiveView`: the simulated object's (x, y, z, yaw), footprint radius and height, read from
    the session's world (None on the robot, where nothing knows them)."""
    world = getattr(session, "world", None)
    if world is None or not hasattr(world, "object_pose"):
        return None

    def truth() -> tuple[Sequence[float], float | None, float | None] | None:
        pose = world.object_pose()
        if pose is None:
            return None
        (x, y, z), orn = pose
        yaw = float(world.client.getEulerFromQuaternion(orn)[2])
        placed = world.object
        return (x, y, z, yaw), getattr(placed, "radius", None), getattr(placed, "height", None)

    return truth


def _text_document(text: str) -> Any:
    import rerun as rr

    return rr.TextDocument(text)


def _text_log(text: str) -> Any:
    import rerun as rr

    return rr.TextLog(text)


# --- the replay of a run record -----------------------------------------------------------------------------
def replay(rec: Any, episodes: Sequence[Mapping[str, Any]], workspace: Any) -> dict[str, int]:
    """Logs recorded episodes (as :func:`gws.data.records.read_episodes` yields them) as the live view's
    entities. On ``time``: scan k at ``k * SCAN_SLOT_S``, then each interaction at its recorded sample times,
    one after the other. Returns counts (episodes, scans, grasps, samples)."""
    z_floor = float(workspace.table_height)
    log_scene(rec, workspace)
    log_channel_names(rec)
    counts = {"episodes": 0, "scans": 0, "grasps": 0, "samples": 0}
    offset = 0.0
    for index, ep in enumerate(episodes):
        rec.set_time("episode", sequence=index)
        rec.set_time("time", duration=offset)
        clear_episode(rec)
        rec.log("episode", _text_log(f"episode {ep.get('id', index)}: {ep.get('object_name', '')} "
                                     f"({ep.get('outcome', '')})"))
        truth = np.asarray(ep.get("true_pose", [np.nan] * 4), np.float64)
        if truth.shape == (4,) and np.all(np.isfinite(truth)):
            log_truth(rec, truth, None, None, z_floor)
        probes, beliefs = ep.get("probes", {}), ep.get("beliefs", {})
        n_scans = len(probes.get("start", []))
        for k in range(n_scans):
            rec.set_time("time", duration=offset + k * SCAN_SLOT_S)
            z = float(probes["z"][k]) if "z" in probes and np.isfinite(probes["z"][k]) else z_floor + 0.01
            contact = probes["contact"][k]
            finger = probes["finger"][k].decode() if "finger" in probes else ""
            log_probe(rec, k, probes["start"][k], probes["end"][k], contact, finger, z)
            if "particles" in beliefs and k < len(beliefs["particles"]):
                pts = beliefs["particles"][k]
                log_belief(rec, pts, np.ones(len(pts)), z_floor)
                log_estimate(rec, beliefs["estimate"][k], float(beliefs["spread"][k]), None, z_floor + 0.002)
        counts["scans"] += n_scans
        offset += n_scans * SCAN_SLOT_S
        estimate = np.asarray(ep.get("estimate", [np.nan, np.nan]), np.float64)
        if np.all(np.isfinite(estimate)):
            rec.set_time("time", duration=offset)
            spread = float(beliefs["spread"][-1]) if len(beliefs.get("spread", [])) else None
            log_estimate(rec, estimate, spread, None, z_floor + 0.002)
        for j, it in enumerate(ep.get("interactions", [])):
            t = np.asarray(it["t"], np.float64)
            start = float(t[0]) if len(t) else 0.0
            rec.set_time("time", duration=offset)
            p = it.get("p_stable")
            adjustment = it.get("adjustment")
            entry = {"trial": j + 1, "mode": it.get("mode", ""),
                     "adjustment": None if adjustment is None or not np.all(np.isfinite(adjustment))
                     else [float(v) for v in adjustment],
                     "bins": None, "p": None if p is None or not np.isfinite(p) else float(p),
                     "held": bool(it["success"]) if it.get("lifted", True) else None}
            log_grasp(rec, j, it["pose"], entry)
            if it.get("frames"):
                log_frames(rec, it["frames"])
            send_haptics(rec, t - start, it["haptics"], offset)
            if len(t):
                rec.set_time("time", duration=offset + float(t[-1] - start))
                log_forces(rec, np.asarray(it["haptics"])[-1], it["pose"])
                offset += float(t[-1] - start)
            counts["grasps"] += 1
            counts["samples"] += len(t)
        counts["episodes"] += 1
    return counts


def replay_run(path: str | Path, save: str | Path | None = None) -> tuple[Path, dict[str, int]]:
    """``gws-data replay``: the run record ``path`` (a ``gws-run`` folder, its ``episodes.h5``, or any record
    file) as the live view's entities, into ``save`` or a spawned viewer. The record is read whole first: a
    damaged one raises :class:`~gws.data.records.RecordError` (naming the file) before anything is written;
    a saved file is written under a temporary name and renamed into place at the end."""
    from gws.config import WorkspaceConfig, build_dataclass
    from gws.data.records import RecordError, open_record, read_episodes

    path = Path(path)
    record = path / "episodes.h5" if path.is_dir() else path
    try:
        episodes = list(read_episodes(record))
        with open_record(record) as f:
            config_yaml = str(f.attrs.get("config", "") or "")
    except RecordError:
        raise
    except (OSError, KeyError, ValueError, TypeError) as e:  # h5py's errors inside a damaged file
        raise RecordError(f"{record}: damaged run record ({type(e).__name__}: {e})") from None
    workspace = WorkspaceConfig()
    if config_yaml:
        import yaml

        try:
            section = (yaml.safe_load(config_yaml) or {}).get("workspace")
            if isinstance(section, dict):
                workspace = build_dataclass(WorkspaceConfig, section, "workspace", str(record))
        except Exception:  # an unreadable config attribute: the default box is drawn
            workspace = WorkspaceConfig()
    part = None if save is None else Path(save).with_name(Path(save).name + ".part")
    rec = open_recording(save, name=f"gws-data replay {record}", into=part)
    try:
        counts = replay(rec, episodes, workspace)
        close_recording(rec)
    except BaseException:
        with contextlib.suppress(Exception):
            close_recording(rec)
        if part is not None:
            part.unlink(missing_ok=True)
        raise
    if part is not None and save is not None:
        os.replace(part, save)
    return record, counts
