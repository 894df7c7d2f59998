"""Reading a collected dataset: its summary, a content digest, and a torch-ready haptic dataset.

:class:`HapticDataset` loads every grasp interaction of a dataset folder (or one record file: ``gws-run``
records are the same format) into memory as fixed windows, built by the same function as the live
encoder's (:func:`gws.models.window.window_arrays`): the 12-D haptics over the window (by default from the
approach to the lift, at the records' own sample rate, downsampled; zero-padded, with the true length), the
controls (mode one-hot and the three finger positions / 255), the success label, the grasp pose, the
adjustment that led to it, the material, and, for each re-grasp, the index of the interaction it
adjusted (so the re-grasp policy can learn "from these haptics, this adjustment, that outcome").
Splits are by episode (an initial grasp and its re-grasps stay together) or by object.

:func:`summarize` also counts the simulator truth the labeller recorded (:mod:`gws.data.records`): the
interactions whose fingers never touched the object before the lift, and the largest force any guarded move
put on the table or walls; a dataset collected before those fields existed says they were not recorded.
"""

from __future__ import annotations

import hashlib
import json
from collections import defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from gws.data.records import (
    RecordError,
    episode_group,
    interaction_group,
    interaction_rate,
    open_record,
    truth_values,
)
from gws.hal.types import material_index
from gws.models.window import PRE_LIFT, WindowSpec, same_rate, stack, window_arrays

VOLATILE_ATTRS = frozenset({"created_utc", "gws_version", "wall_time_s", "config", "plan_digest"})
"""Attributes that are not content: times and versions (they differ between two runs of the same
collection), and the configuration the data was made with (its YAML, and ``plan_digest``, a hash of it): a
change of the config's layout that leaves every recorded value the same leaves the content digest too."""


def dataset_files(path: str | Path) -> list[Path]:
    """``path`` itself when it is a record file, else the ``*.h5`` files of the folder, sorted."""
    p = Path(path)
    if p.is_file():
        return [p]
    if not p.is_dir():
        raise RecordError(f"{p}: no such dataset file or folder")
    files = sorted(p.glob("*.h5"))
    if not files:
        raise RecordError(f"{p}: holds no *.h5 record files")
    return files


# --- summary and digest ------------------------------------------------------------------------------------
@dataclass
class Rate:
    n: int = 0
    ok: int = 0

    def add(self, success: bool) -> None:
        self.n += 1
        self.ok += bool(success)

    @property
    def rate(self) -> float:
        return self.ok / self.n if self.n else float("nan")


@dataclass(frozen=True)
class Labelled:
    """One labelled grasp interaction of a dataset: its kind (``initial``, ``regrasp``), the object, its group
    (``A``/``B`` of the object file, "" for none), material, and whether it held."""

    kind: str
    object: str
    group: str
    material: str
    success: bool


@dataclass
class Summary:
    path: Path
    files: int = 0
    bytes: int = 0
    schema_versions: set[int] = field(default_factory=set)
    episodes: int = 0
    interactions: int = 0
    samples: int = 0
    frames: int = 0
    objects: set[str] = field(default_factory=set)
    by_set: dict[str, Rate] = field(default_factory=lambda: defaultdict(Rate))
    by_kind: dict[str, Rate] = field(default_factory=lambda: defaultdict(Rate))
    by_material: dict[str, Rate] = field(default_factory=lambda: defaultdict(Rate))
    by_mode: dict[str, Rate] = field(default_factory=lambda: defaultdict(Rate))
    damaged: list[str] = field(default_factory=list)
    cut_short: int = 0
    """Episodes with a ``fault`` note: a run's safe stop, or a collection episode whose re-grasps stopped."""
    unlabelled: int = 0
    """Interactions let go before the lift (no label; not in the rates)."""
    touch_known: int = 0
    """Interactions whose record says (simulator truth) whether the fingers touched the object before the lift."""
    never_touched: int = 0
    """Of those, the ones whose fingers never touched it between the approach and the lift."""
    static_force_known: int = 0
    """Interactions whose record holds the peak static force (simulator truth)."""
    stalled_open: int = 0
    """Interactions whose every finger stayed below :data:`STALL_POSITION` from the approach to the lift (what
    the recorded positions show: fingers stopped at once, as on the box floor)."""
    peak_static_force: float = float("nan")
    """N, the largest force any guarded move put on the table or walls (NaN: not recorded)."""
    labelled: list[Labelled] = field(default_factory=list)
    """Every labelled interaction, in the files' order (the rates above count these)."""

    @property
    def success(self) -> Rate:
        total = Rate()
        for r in self.by_kind.values():
            total.n += r.n
            total.ok += r.ok
        return total

    def as_dict(self) -> dict[str, Any]:
        def rates(d: dict[str, Rate]) -> dict[str, Any]:
            return {k: {"interactions": r.n, "successes": r.ok, "success_rate": r.rate} for k, r in sorted(d.items())}

        return {"path": str(self.path), "files": self.files, "bytes": self.bytes,
                "schema_versions": sorted(self.schema_versions), "episodes": self.episodes,
                "interactions": self.interactions, "samples": self.samples, "frames": self.frames,
                "objects": len(self.objects), "success_rate": self.success.rate, "by_set": rates(self.by_set),
                "by_kind": rates(self.by_kind), "by_material": rates(self.by_material),
                "by_mode": rates(self.by_mode), "cut_short": self.cut_short, "unlabelled": self.unlabelled,
                "stalled_open": self.stalled_open,
                "truth": self.truth_dict(), "damaged": self.damaged}

    def truth_dict(self) -> dict[str, Any]:
        """The simulator-truth figures: ``None`` for one the dataset did not record."""
        touched = None if not self.touch_known else {
            "interactions": self.touch_known, "never_touched": self.never_touched,
            "never_touched_share": self.never_touched / self.touch_known,
            "unknown": self.interactions - self.touch_known}
        force = None if not self.static_force_known else {
            "interactions": self.static_force_known, "peak_n": self.peak_static_force,
            "unknown": self.interactions - self.static_force_known}
        return {"never_touched_before_lift": touched, "peak_static_force": force}

    def _add_truth(self, attrs: Any) -> None:
        truth = truth_values(attrs)
        touched = truth["truth_touched_before_lift"]
        if np.isfinite(touched):
            self.touch_known += 1
            self.never_touched += touched == 0.0
        force = truth["truth_peak_static_force"]
        if np.isfinite(force):
            self.static_force_known += 1
            self.peak_static_force = force if not np.isfinite(self.peak_static_force) else max(
                self.peak_static_force, force)


STALL_POSITION = 5
"""Of 255: a finger whose recorded position stays below this until the lift never closed."""


def stalled_open(ig: h5py.Group) -> bool:
    """Whether every finger of a recorded interaction stayed below :data:`STALL_POSITION` from its first sample
    to the lift (its ``lift`` event; the whole record when it has none)."""
    controls, t = ig["controls"][()], ig["t"][()]
    lift = json.loads(str(ig.attrs["events"])).get("lift", np.inf) if "events" in ig.attrs else np.inf
    before = controls[t <= lift]
    return bool(len(before)) and bool((before[:, 1:4].max(axis=0) < STALL_POSITION).all())


def summarize(path: str | Path) -> Summary:
    """Counts over every record file; a file that does not read is listed in ``damaged`` by name."""
    s = Summary(Path(path))
    for f in dataset_files(path):
        s.files += 1
        s.bytes += f.stat().st_size
        try:
            with open_record(f) as h:
                s.schema_versions.add(int(h.attrs["schema_version"]))
                for eid in h["episodes"]:
                    g = episode_group(h, eid, f.name)
                    s.episodes += 1
                    s.cut_short += bool(str(g.attrs.get("fault", "")))
                    obj, group = str(g.attrs["object_name"]), str(g.attrs.get("object_group", ""))
                    s.objects.add(obj)
                    set_name = str(g.attrs.get("collection", "")) or "run"
                    material = str(g.attrs["object_material"]) or "unknown"
                    for j in g["interactions"]:
                        ig = interaction_group(g, j, f.name)
                        ok = bool(ig.attrs["success"])
                        s.interactions += 1
                        s.samples += int(ig["haptics"].shape[0])
                        s.frames += sum(1 for e in ig.get("frames", {}) if "rgb" in ig["frames"][e])
                        s._add_truth(ig.attrs)
                        s.stalled_open += stalled_open(ig)
                        if not bool(ig.attrs.get("lifted", True)):  # let go before the lift: no label
                            s.unlabelled += 1
                            continue
                        s.by_set[set_name].add(ok)
                        s.by_kind[str(ig.attrs["kind"])].add(ok)
                        s.by_material[material].add(ok)
                        s.by_mode[str(ig.attrs["mode"])].add(ok)
                        s.labelled.append(Labelled(str(ig.attrs["kind"]), obj, group, material, ok))
        except (RecordError, OSError, KeyError) as e:
            s.damaged.append(f"{f.name}: {e}")
    return s


def content_digest(path: str | Path) -> str:
    """A hash of everything a dataset holds except times, versions and the config it was made with
    (:data:`VOLATILE_ATTRS`): two collections with the same seed and config have the same digest, whatever
    the workers or resumes."""
    h = hashlib.sha256()

    def feed(name: str, node: h5py.HLObject) -> None:
        h.update(name.encode())
        for k in sorted(node.attrs):
            if k not in VOLATILE_ATTRS:
                v = node.attrs[k]
                h.update(k.encode())
                h.update(np.asarray(v).tobytes() if not isinstance(v, str) else v.encode())
        if isinstance(node, h5py.Dataset):
            h.update(np.ascontiguousarray(node[()]).tobytes())

    for f in dataset_files(path):
        with open_record(f) as root:
            h.update(f.name.encode())
            feed("/", root)
            root.visititems(feed)
    return h.hexdigest()[:32]


# --- the torch-ready dataset -------------------------------------------------------------------------------
@dataclass
class Split:
    train: np.ndarray
    test: np.ndarray


class HapticDataset:
    """Every interaction of a dataset as fixed-length windows (numpy, float32) with a torch view.

    The windows come from :func:`gws.models.window.window_arrays`, the function the live encoder uses, over
    ``window`` (default :data:`~gws.models.window.PRE_LIFT`: approach to lift, downsampled by 2;
    ``WindowSpec(end=None, length_s=3.0, downsample=1)`` is the 3 s window of 100 Hz samples this loader
    used to give). Arrays (N interactions, L = ``window.steps(rate_hz)``): ``haptics`` (N, L, 12) N of
    force; ``controls`` (N, L, 6) = mode one-hot (pinch, normal, wide) and finger A, B, C positions / 255;
    ``lengths`` (N,) valid steps; ``success`` (N,) 0/1; ``pose`` (N, 4); ``adjustment`` (N, 4) (NaN for
    initial grasps); ``material`` (N,) index into :data:`~gws.hal.types.MATERIAL_CLASSES` (-1 unknown);
    ``mode`` (N,) index into GRASP_MODES; ``previous`` (N,) the interaction a re-grasp adjusted (-1 for
    initial grasps); ``episode`` (N,) episode number; and the lists ``episode_ids``, ``objects`` (per
    interaction). ``rate_hz`` is the sample rate of the records (each interaction's ``rate_hz`` attribute,
    inferred from its ``t`` in files written before it): one rate for the whole dataset, as the windows
    must share a time base; a dataset mixing rates is refused naming both."""

    def __init__(self, path: str | Path | Sequence[str | Path], *, window: WindowSpec = PRE_LIFT) -> None:
        paths = [path] if isinstance(path, str | Path) else list(path)
        files = [(k, f) for k, p in enumerate(paths) for f in dataset_files(p)]
        self.window = window
        self.rate_hz: float | None = None
        self._rate_file: Path | None = None
        rows: dict[str, list[Any]] = defaultdict(list)
        self.episode_ids: list[str] = []
        self.objects: list[str] = []
        for k, f in files:
            self._load(f, rows, k)
        n = len(rows["success"])
        if n == 0 or self.rate_hz is None:
            raise RecordError(f"{', '.join(str(p) for p in paths)}: no grasp interactions with haptics")
        self.steps = window.steps(self.rate_hz)
        """The windows' padded length in steps."""
        haptics, controls, lengths = stack(rows["windows"])
        self.haptics: np.ndarray = haptics
        self.controls: np.ndarray = controls
        self.lengths: np.ndarray = lengths
        self.success: np.ndarray = np.asarray(rows["success"], np.float32)
        self.pose: np.ndarray = np.asarray(rows["pose"], np.float32)
        self.adjustment: np.ndarray = np.asarray(rows["adjustment"], np.float32)
        self.material: np.ndarray = np.asarray(rows["material"], np.int64)
        self.mode: np.ndarray = np.asarray(rows["mode"], np.int64)
        self.previous: np.ndarray = np.asarray(rows["previous"], np.int64)
        self.labelled: np.ndarray = np.asarray(rows["labelled"], bool).reshape(-1)
        """False for a grasp gws-run let go before lifting: its ``success`` is no label (train on the rest)."""
        self.episode: np.ndarray = np.asarray(rows["episode"], np.int64)
        self.part: np.ndarray = np.asarray(rows["part"], np.int64)
        """(N,) which of the paths given (0, 1, ...) the interaction came from."""

    def _rate(self, f: Path, where: str, ig: h5py.Group, t: np.ndarray) -> float:
        rate = interaction_rate(ig, t)
        if rate is None:
            raise RecordError(f"{f}: {where}: no rate_hz attribute and too few samples to infer the rate")
        if self.rate_hz is None:
            self.rate_hz, self._rate_file = rate, f
        elif not same_rate(rate, self.rate_hz):
            raise RecordError(f"{f}: {where}: sampled at {rate:g} Hz, {self._rate_file} at {self.rate_hz:g} Hz: "
                              "one dataset needs one sample rate")
        return self.rate_hz

    def _load(self, f: Path, rows: dict[str, list[Any]], part: int = 0) -> None:
        with open_record(f) as h:
            for eid in h["episodes"]:
                g = episode_group(h, eid, f)
                ep_no = len(self.episode_ids)
                self.episode_ids.append(str(eid))
                mat = material_index(str(g.attrs["object_material"]), unknown=-1)
                prev = -1
                for j in sorted(g["interactions"]):
                    ig = interaction_group(g, j, f)
                    t = ig["t"][()]
                    if t.size == 0:
                        continue
                    where = f"episode {eid} interaction {j}"
                    rate = self._rate(f, where, ig, t)
                    try:
                        w = window_arrays(t, ig["haptics"][()], ig["controls"][()], json.loads(ig.attrs["events"]),
                                          rate, self.window)
                    except ValueError as e:
                        raise RecordError(f"{f}: {where}: {e}") from e
                    rows["windows"].append(w)
                    rows["success"].append(float(bool(ig.attrs["success"])))
                    rows["labelled"].append(bool(ig.attrs.get("lifted", True)))
                    rows["pose"].append(ig.attrs["pose"])
                    rows["adjustment"].append(ig.attrs["adjustment"])
                    rows["material"].append(mat)
                    rows["mode"].append(int(ig.attrs["mode_index"]))
                    here = len(rows["success"]) - 1
                    rows["previous"].append(prev if str(ig.attrs["kind"]) == "regrasp" else -1)
                    rows["episode"].append(ep_no)
                    rows["part"].append(part)
                    prev = here
                    self.objects.append(str(g.attrs["object_name"]))

    def __len__(self) -> int:
        return int(self.success.shape[0])

    def __getitem__(self, i: int) -> dict[str, Any]:
        import torch

        return {"haptics": torch.from_numpy(self.haptics[i]), "controls": torch.from_numpy(self.controls[i]),
                "length": int(self.lengths[i]), "success": torch.tensor(self.success[i]),
                "pose": torch.from_numpy(self.pose[i]), "adjustment": torch.from_numpy(self.adjustment[i]),
                "material": int(self.material[i]), "mode": int(self.mode[i]), "previous": int(self.previous[i])}

    def torch(self, indices: Iterable[int] | None = None) -> Any:
        """A ``torch.utils.data.Dataset`` over ``indices`` (default: all)."""
        import torch.utils.data

        data = self

        class View(torch.utils.data.Dataset):
            def __len__(self) -> int:
                return len(data)

            def __getitem__(self, i: int) -> dict[str, Any]:
                return data[i]

        idx = np.arange(len(self)) if indices is None else np.asarray(list(indices), np.int64)
        return torch.utils.data.Subset(View(), idx.tolist())

    def split_by_episode(self, held_out: float = 0.1, seed: int = 0) -> Split:
        """About ``held_out`` of the episodes (all their interactions) for test, chosen by ``seed``."""
        _check_fraction(held_out)
        return hold_out_episodes(self.episode, int(round(held_out * len(np.unique(self.episode)))), seed)

    def split_by_object(self, held_out: float | Sequence[str] = 0.1, seed: int = 0) -> Split:
        """The interactions of held-out objects for test: the named ones, or a ``held_out`` fraction."""
        names = sorted(set(self.objects))
        if isinstance(held_out, float | int):
            _check_fraction(float(held_out))
            rng = np.random.default_rng(seed)
            test = set(rng.choice(names, int(round(held_out * len(names))), replace=False).tolist())
        else:
            test = set(held_out)
            unknown = test - set(names)
            if unknown:
                raise ValueError(f"held-out objects {sorted(unknown)} are not in the dataset ({len(names)} objects)")
        mask = np.array([o in test for o in self.objects])
        return Split(np.flatnonzero(~mask), np.flatnonzero(mask))


def mixed_split(data: HapticDataset, own: np.ndarray, held_out: float, seed: int, ratio: float) -> Split:
    """Training on a dataset of one's own mixed with another (fine-tuning on a robot's grasps with simulated
    ones beside them): ``held_out`` of the own episodes (``own``: a mask per interaction) for test, the rest
    of them for training, and about ``ratio`` times as many interactions of the other dataset's episodes
    (whole episodes, drawn with ``seed``; all of them when it has fewer) for training too. The held-out
    interactions are the own dataset's alone: the model is measured where it will run."""
    _check_fraction(held_out)
    if ratio < 0:
        raise ValueError(f"--mix-ratio {ratio:g}: expected a number >= 0 (simulated interactions per own one)")
    own = np.asarray(own, bool)
    own_eps = np.unique(data.episode[own])
    if len(own_eps) == 0:
        raise ValueError("no interactions of the dataset's own to train on (only the --mix dataset's)")
    base = hold_out_episodes(data.episode[own], int(round(held_out * len(own_eps))), seed)
    own_idx = np.flatnonzero(own)
    train, test = own_idx[base.train], own_idx[base.test]
    other = np.flatnonzero(~own)
    want = int(round(ratio * len(train)))
    chosen: list[int] = []
    if want and len(other):
        rng = np.random.default_rng(seed + 1)
        for ep in rng.permutation(np.unique(data.episode[other])):
            chosen += np.flatnonzero(data.episode == ep).tolist()
            if len(chosen) >= want:
                break
    return Split(np.sort(np.concatenate([train, np.asarray(chosen, np.int64)])), test)


def hold_out_episodes(episode: np.ndarray, n_test: int, seed: int) -> Split:
    """``n_test`` of the episodes in ``episode`` (one number per interaction), drawn with ``seed``, for test,
    the rest for training: an initial grasp and its re-grasps stay on one side."""
    episodes = np.unique(episode)
    rng = np.random.default_rng(seed)
    test_eps = rng.choice(episodes, n_test, replace=False).tolist() if n_test else []
    mask = np.isin(episode, test_eps)
    return Split(np.flatnonzero(~mask), np.flatnonzero(mask))


def _check_fraction(x: float) -> None:
    if not 0.0 <= x < 1.0:
        raise ValueError(f"held_out={x}: expected a fraction in [0, 1)")
