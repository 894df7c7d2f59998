"""``gws-eval perception``: the paper's two perception tables, ours beside the paper's numbers.

``gws-eval perception --data DIR --test-data DIR2 --features CKPT_DIR --report FILE.json --out REPORT.md``
compares three haptic feature types (the auto-encoder's latent H from the checkpoint, sparse coding on
spectrograms, hand-crafted signals at three events: :mod:`gws.models.baselines`) under two classifiers (a
5-layer fully connected network and a linear SVM: :mod:`gws.models.classifiers`) on two tasks:

- material recognition (7 classes, mean class accuracy) on the training set's interactions, on two
  windows: the paper's, with the lift (``--features-with-lift``'s window, by default approach + 3 s; the
  paper's material task is passive, no decision follows it, so the lift may be in it), and the pre-lift
  window (approach to lift, what stability uses). Each with objects held out whole, the headline (folds of
  the training objects, every object's interactions in one fold, each material's objects spread over the
  folds; each fold tested by classifiers trained on the other objects), and beside it the paper's protocol
  (classifiers trained on 80 % of the interactions, split by episode, tested on the other 20 %: the test
  episodes' objects are in training too); a confusion matrix per cell. The with-lift auto-encoder row uses
  the ``--features-with-lift`` checkpoint (trained on that window, as the paper did:
  ``gws-train features --window lift``) or, without one, the ``--features`` encoder run over the longer
  window (its LSTM takes any length, but it never saw a lift); the report names each row's encoder;
- grasp stability (binary accuracy, the majority-class rate beside it): trained on the training set,
  tested on the test objects' interactions (``gws-collect --protocol test``), from the pre-lift window
  (the headline: what the robot knows before it lifts) and from the with-lift window (labelled detection:
  it sees the object fall or stay).

Every cell has a 95 % interval: Wilson's for an accuracy, a percentile bootstrap over the test
interactions (seeded) for a mean class accuracy. Each auto-encoder-vs-baseline pair (same classifier, same
test items) gets the paired difference of accuracy with a 95 % interval from a bootstrap over objects (each
object's test items resampled together) and an exact McNemar p-value (:mod:`gws.app.stats`). The
features are learned on the whole training set without labels (the paper's protocol); the baselines use
the same windows as the auto-encoder. Beside the tables: the material confusion matrix of each window, a
t-SNE (or PCA) of H coloured by success and by material, and the auto-encoder's reconstruction of a few
test interactions (PNGs next to REPORT.md).

Exit codes: 0 done, 2 bad input (a dataset, a checkpoint, an option: one line naming it), 130 interrupted.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime as _dt
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

from gws.app.config import non_negative_int
from gws.app.console import make_console
from gws.app.stats import wilson
from gws.config.atomic import replacing, write_json
from gws.data.dataset import HapticDataset, hold_out_episodes
from gws.data.records import RecordError
from gws.hal.types import MATERIAL_CLASSES
from gws.models.baselines import HandCraftedFeatures, SparseCodingFeatures
from gws.models.classifiers import (
    DeepClassifier,
    LinearSVM,
    accuracy,
    bootstrap_interval,
    confusion_matrix,
    mean_class_accuracy,
)

FEATURES = ("autoencoder", "sparse_coding", "hand_crafted")
FEATURE_LABELS = {"autoencoder": "Auto-encoder (ours)", "sparse_coding": "Sparse coding (Roberge et al. 2016)",
                  "hand_crafted": "Hand crafted (Spiers et al. 2016)"}
CLASSIFIER_NAMES = ("deep", "svm")
CLASSIFIER_LABELS = {"deep": "Deep network", "svm": "SVM"}
PAPER = {
    "material": {"autoencoder": {"deep": 42.86, "svm": 40.68}, "sparse_coding": {"deep": 36.35, "svm": 35.93},
                 "hand_crafted": {"deep": 33.50, "svm": 33.66}},
    "stability": {"autoencoder": {"deep": 85.92, "svm": 84.50}, "sparse_coding": {"deep": 81.37, "svm": 80.12},
                  "hand_crafted": {"deep": 82.54, "svm": 82.66}},
}
"""The paper's Tables I and II (docs/method.md#results), in percent."""
TARGETS = {"material": 65.0, "stability": 93.0}
"""Issue 12's targets for the auto-encoder's features: material >= 65 %, pre-lift stability >= 93 %."""


class EvalInputError(ValueError):
    """Bad input to the evaluation: the message names the dataset, checkpoint or option."""


# --- the data -------------------------------------------------------------------------------------------
@dataclass
class Part:
    """The interactions of one dataset over one window, as arrays."""

    haptics: np.ndarray
    controls: np.ndarray
    lengths: np.ndarray
    success: np.ndarray
    """(N,) int 0/1."""
    material: np.ndarray
    """(N,) index into MATERIAL_CLASSES, -1 unknown."""
    episode: np.ndarray
    objects: np.ndarray
    """(N,) object names."""
    rate_hz: float = 100.0
    """Steps per second of the windows (the records' rate over the window's downsampling)."""
    source: str = ""

    def __len__(self) -> int:
        return int(self.lengths.shape[0])

    def take(self, idx: np.ndarray) -> Part:
        return dataclasses.replace(self, haptics=self.haptics[idx], controls=self.controls[idx],
                                   lengths=self.lengths[idx], success=self.success[idx],
                                   material=self.material[idx], episode=self.episode[idx],
                                   objects=self.objects[idx])

    def describe(self) -> str:
        return (f"{self.source}: {len(self)} interactions, {len(np.unique(self.episode))} episodes, "
                f"{len(np.unique(self.objects))} objects, success {100 * self.success.mean():.1f} %")


def load_part(path: str | Path, window: Any) -> Part:
    """A dataset folder (or record file) over ``window`` (a :class:`~gws.models.window.WindowSpec`)."""
    ds = HapticDataset(path, window=window)
    return Part(haptics=ds.haptics, controls=ds.controls, lengths=ds.lengths,
                success=ds.success.astype(np.int64), material=ds.material, episode=ds.episode,
                objects=np.asarray(ds.objects), rate_hz=float(ds.rate_hz) / int(window.downsample), source=str(path))


class Extractor(Protocol):
    def fit(self, haptics: np.ndarray, controls: np.ndarray, lengths: np.ndarray) -> Any: ...

    def transform(self, haptics: np.ndarray, controls: np.ndarray, lengths: np.ndarray) -> np.ndarray: ...


class Encoder(Protocol):
    """What the evaluation needs of :class:`gws.models.encoder.FeatureEncoder`."""

    window: Any

    def encode_batch(self, haptics: np.ndarray, controls: np.ndarray, lengths: np.ndarray) -> np.ndarray: ...

    def reconstruct_batch(self, haptics: np.ndarray, controls: np.ndarray, lengths: np.ndarray) -> np.ndarray: ...


@dataclass
class EncoderFeatures:
    """The auto-encoder's H as a feature extractor (learned already: ``fit`` does nothing)."""

    encoder: Encoder

    def fit(self, haptics: np.ndarray, controls: np.ndarray, lengths: np.ndarray) -> EncoderFeatures:
        return self

    def transform(self, haptics: np.ndarray, controls: np.ndarray, lengths: np.ndarray) -> np.ndarray:
        return np.asarray(self.encoder.encode_batch(haptics, controls, lengths), np.float32)


@dataclass
class Settings:
    """How the evaluation runs (the command's options)."""

    seed: int = 0
    train_fraction: float = 0.8
    """Material, the paper's protocol: the fraction of the training set's episodes to train on."""
    object_folds: int = 5
    """Material, objects held out: folds of the training objects."""
    bootstrap: int = 1000
    embedding: str = "tsne"
    deep: dict[str, Any] = field(default_factory=dict)
    """Keyword arguments of :class:`DeepClassifier` (e.g. epochs, hidden)."""
    svm: dict[str, Any] = field(default_factory=dict)
    sparse: dict[str, Any] = field(default_factory=dict)
    """Keyword arguments of :class:`SparseCodingFeatures` (e.g. atoms)."""
    figures: bool = True
    threads: int = 1
    """torch CPU threads (the encoder and the deep network)."""


# --- progress --------------------------------------------------------------------------------------------
class Steps:
    """Progress over the evaluation's steps: a rich bar on a terminal, else a line per step."""

    def __init__(self, console: Console, total: int, live: bool) -> None:
        self.console, self.live, self.total, self.done = console, live, total, 0
        self.progress = Progress(TextColumn("[bold]evaluating"), BarColumn(), MofNCompleteColumn(),
                                 TextColumn("{task.description}"), TimeElapsedColumn(), TextColumn("ETA"),
                                 TimeRemainingColumn(), console=console, disable=not live)
        self.task = self.progress.add_task("", total=total)
        self.t0 = time.perf_counter()

    def start(self, what: str) -> None:
        if self.live:
            self.progress.update(self.task, description=what)
        else:
            self.console.print(f"  [{self.done + 1}/{self.total}] {what} ({time.perf_counter() - self.t0:.0f} s)",
                               highlight=False, markup=False)

    def advance(self) -> None:
        self.done += 1
        self.progress.update(self.task, advance=1)

    def set_total(self, total: int) -> None:
        self.total = total
        self.progress.update(self.task, total=total)

    def __enter__(self) -> Steps:
        self.progress.__enter__()
        return self

    def __exit__(self, *exc: Any) -> None:
        self.progress.__exit__(*exc)


class _Quiet:
    def start(self, what: str) -> None:
        pass

    def advance(self) -> None:
        pass

    def set_total(self, total: int) -> None:
        pass


# --- the pieces ------------------------------------------------------------------------------------------
def episode_split(episode: np.ndarray, train_fraction: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(train, test) indices: ``train_fraction`` of the episodes (all their interactions) to train on."""
    n_eps = len(np.unique(episode))
    n_test = max(1, int(round((1.0 - train_fraction) * n_eps)))
    if n_test >= n_eps:
        raise EvalInputError(f"{n_eps} episodes: too few to hold {100 * (1 - train_fraction):.0f} % out")
    split = hold_out_episodes(episode, n_test, seed)
    return split.train, split.test


def object_folds(objects: np.ndarray, material: np.ndarray, folds: int, seed: int) -> np.ndarray:
    """Per interaction its fold (0..k-1): every object in one fold, each material's objects spread over the
    folds (shuffled with ``seed``), so each fold holds about 1/k of each material's objects."""
    names = np.unique(objects)
    k = max(2, min(folds, len(names)))
    mat_of = {n: int(material[objects == n][0]) for n in names}
    rng = np.random.default_rng(seed)
    fold_of: dict[str, int] = {}
    offset = 0
    for m in sorted(set(mat_of.values())):
        members = [n for n in names if mat_of[n] == m]
        rng.shuffle(members)
        for i, n in enumerate(members):
            fold_of[n] = (offset + i) % k
        offset += len(members)
    return np.array([fold_of[o] for o in objects], np.int64)


def _classifier(name: str, settings: Settings, balanced: bool, **fixed: Any) -> Any:
    if name == "deep":
        return DeepClassifier(**{"seed": settings.seed, "balanced": balanced, "threads": settings.threads,
                                 **settings.deep, **fixed})
    return LinearSVM(**{"seed": settings.seed, "balanced": balanced, **settings.svm, **fixed})



def _score_material(cell: dict, cname: str, y: np.ndarray, pred: np.ndarray, settings: Any) -> None:
    """Writes classifier ``cname``'s material scores of predictions ``pred`` for labels ``y`` into ``cell``: mean
    class accuracy and its interval, plain accuracy, and the confusion matrix (rows true)."""
    cell[cname] = _pct(mean_class_accuracy(y, pred))
    cell[f"{cname}_ci"] = [_pct(v) for v in _interval(y, pred, "mca", settings)]
    cell[f"{cname}_accuracy"] = _pct(accuracy(y, pred))
    cell["confusion"][cname] = confusion_matrix(y, pred, len(MATERIAL_CLASSES)).tolist()

def _interval(y: np.ndarray, pred: np.ndarray, metric: str, settings: Settings) -> tuple[float, float]:
    if metric == "accuracy":
        return wilson(int(np.sum(y == pred)), len(y))
    return bootstrap_interval(y, pred, mean_class_accuracy, resamples=settings.bootstrap, seed=settings.seed)


def _score(y: np.ndarray, pred: np.ndarray, metric: str) -> float:
    return accuracy(y, pred) if metric == "accuracy" else mean_class_accuracy(y, pred)


def _pct(x: float) -> float:
    return round(100.0 * float(x), 2)


def _features(extractors: dict[str, Extractor], train: Part, tests: Sequence[Part], steps: Any,
              window: str) -> tuple[dict[str, list[np.ndarray]], dict[str, dict[str, float]]]:
    """Each extractor fitted on ``train`` (no labels) and applied to ``train`` and each of ``tests``."""
    out: dict[str, list[np.ndarray]] = {}
    times: dict[str, dict[str, float]] = {}
    for name, ex in extractors.items():
        steps.start(f"{name} features, {window}")
        t0 = time.perf_counter()
        ex.fit(train.haptics, train.controls, train.lengths)
        t1 = time.perf_counter()
        out[name] = [ex.transform(p.haptics, p.controls, p.lengths) for p in (train, *tests)]
        t2 = time.perf_counter()
        n = len(train) + sum(len(p) for p in tests)
        times[name] = {"fit_s": round(t1 - t0, 3), "transform_s": round(t2 - t1, 3),
                       "transform_ms_per_interaction": round(1000 * (t2 - t1) / max(n, 1), 4),
                       "dim": int(out[name][0].shape[1])}
        steps.advance()
    return out, times


def _cell(name: str, x_train: np.ndarray, y_train: np.ndarray, groups: np.ndarray, x_test: np.ndarray,
          settings: Settings, balanced: bool, cell: dict[str, Any], **fixed: Any) -> tuple[np.ndarray, Any]:
    """Fits classifier ``name`` and predicts ``x_test``; notes its fit time (and the SVM's C) in ``cell``."""
    clf = _classifier(name, settings, balanced, **fixed)
    t0 = time.perf_counter()
    clf.fit(x_train, y_train, groups=groups)
    cell.setdefault("fit_s", {})[name] = round(cell.get("fit_s", {}).get(name, 0.0) + time.perf_counter() - t0, 3)
    if isinstance(clf, LinearSVM):
        cell["svm_C"], cell["svm_converged"] = clf.chosen_C, bool(clf.converged and cell.get("svm_converged", True))
    return clf.predict(x_test), clf


def _svm_solver(settings: Settings) -> str:
    return str(settings.svm.get("solver", "liblinear"))


def _windows(enc_pre: Encoder, enc_with: Encoder | None) -> tuple[Any, Any]:
    """(pre-lift window, with-lift window): the pre-lift encoder's, and the second encoder's or, without
    one, :data:`~gws.models.window.WITH_LIFT` at the pre-lift encoder's downsampling."""
    from gws.models.window import WITH_LIFT

    pre = enc_pre.window
    with_lift = enc_with.window if enc_with is not None else dataclasses.replace(WITH_LIFT, downsample=pre.downsample)
    return pre, with_lift


WINDOW_KEYS = ("with_lift", "pre_lift")
"""The material table's windows, the paper's first: the paper's material task is passive (no decision
follows it), so its window may hold the lift; stability keeps the pre-lift rule as its headline."""
WINDOW_LABELS = {"with_lift": "paper's window, with the lift", "pre_lift": "pre-lift window"}
BASELINES = ("sparse_coding", "hand_crafted")
"""The features the auto-encoder is compared with, pair by pair (same classifier, same test items)."""


def step_count(settings: Settings, with_lift_encoder: bool = True, folds: int | None = None) -> int:
    """The steps of :func:`evaluate` (``folds``: the object folds it makes, default ``settings.object_folds``).
    Both windows have all three feature types (the with-lift auto-encoder row without a second checkpoint
    is the pre-lift encoder's), so ``with_lift_encoder`` no longer changes the count."""
    feats = 3 + 3
    material = 2 * 3 * 2 * (1 + (settings.object_folds if folds is None else folds))
    stability = 2 * 3 * 2
    return feats + material + stability + (1 if settings.figures else 0)


def _paired(y: np.ndarray, preds: dict[str, np.ndarray], groups: np.ndarray, settings: Settings) -> dict[str, Any]:
    """Each baseline against the auto-encoder on the same test items: the paired difference of accuracy (share
    of items right, auto-encoder minus baseline) with its 95 % interval from a bootstrap over ``groups``
    (objects: each object's items resampled together), and the exact McNemar test (:mod:`gws.app.stats`)."""
    from gws.app.stats import mcnemar_exact, paired_bootstrap

    out: dict[str, Any] = {}
    if "autoencoder" not in preds:
        return out
    a = (preds["autoencoder"] == y).astype(np.int64)
    for base in BASELINES:
        if base not in preds:
            continue
        b = (preds[base] == y).astype(np.int64)
        d = paired_bootstrap(a, b, groups, settings.bootstrap, np.random.default_rng(settings.seed))
        mc = mcnemar_exact(a, b)
        out[base] = {"difference": _pct(d.difference), "ci": [_pct(v) for v in d.interval], "objects": d.groups,
                     "autoencoder_only": mc.a_only, "baseline_only": mc.b_only, "mcnemar_p": float(mc.p_value)}
    return out


def _material_window(mat: Part, x: dict[str, np.ndarray], tr: np.ndarray, te: np.ndarray, folds: np.ndarray,
                     settings: Settings, steps: Any, label: str, source: str,
                     times: dict[str, dict[str, float]]) -> dict[str, Any]:
    """Material recognition over one window: per feature type and classifier the 80/20 cell (train ``tr``,
    test ``te``) and the objects-held-out cell (``folds``: each fold tested by classifiers trained on the
    other folds' objects, predictions pooled), each with its confusion matrix; then the auto-encoder
    against each baseline, paired, on both protocols."""
    k = int(folds.max()) + 1
    block: dict[str, Any] = {}
    y, y_te = mat.material, mat.material[te]
    preds: dict[str, dict[str, dict[str, np.ndarray]]] = {"split_80_20": {}, "held_out_objects": {}}
    for fname in FEATURES:
        if fname not in x:
            continue
        row: dict[str, Any] = {"paper": PAPER["material"][fname], "n": int(len(te)),
                               "held_out_objects": {"n": int(len(mat))}, "confusion": {}}
        ho = row["held_out_objects"]
        ho["confusion"] = {}
        for cname in CLASSIFIER_NAMES:
            steps.start(f"material, {label}, {fname} + {cname}")
            pred, clf = _cell(cname, x[fname][tr], y[tr], mat.episode[tr], x[fname][te], settings, True, row)
            steps.advance()
            _score_material(row, cname, y_te, pred, settings)
            preds["split_80_20"].setdefault(cname, {})[fname] = pred
            # the folds reuse the SVM's C chosen above (one grid search per feature type, not per fold)
            fixed = {"C": clf.chosen_C} if isinstance(clf, LinearSVM) else {}
            pooled = np.full(len(mat), -1, np.int64)
            for f in range(k):
                steps.start(f"material, {label}, objects held out (fold {f + 1}/{k}), {fname} + {cname}")
                trf, tef = np.flatnonzero(folds != f), np.flatnonzero(folds == f)
                shared = set(mat.objects[trf]) & set(mat.objects[tef])
                if shared:  # the protocol's promise, checked where it is used
                    raise AssertionError(f"fold {f + 1}: objects {sorted(shared)} on both sides")
                if len(np.unique(y[trf])) < 2:
                    raise EvalInputError(f"{source}: fold {f + 1} leaves fewer than two materials to "
                                         "train on: too few objects for --object-folds")
                pooled[tef], _ = _cell(cname, x[fname][trf], y[trf], mat.episode[trf], x[fname][tef], settings,
                                       True, ho, **fixed)
                steps.advance()
            _score_material(ho, cname, y, pooled, settings)
            preds["held_out_objects"].setdefault(cname, {})[fname] = pooled
        row["features"] = times[fname]
        block[fname] = row
    block["paired"] = {
        "held_out_objects": {c: _paired(y, p, mat.objects, settings) for c, p in preds["held_out_objects"].items()},
        "split_80_20": {c: _paired(y_te, p, mat.objects[te], settings) for c, p in preds["split_80_20"].items()},
    }
    return block


def evaluate(train_pre: Part, test_pre: Part, train_with: Part, test_with: Part, enc_pre: Encoder,
             enc_with: Encoder | None, settings: Settings, steps: Any = None,
             figures_dir: Path | None = None, encoder_names: dict[str, str] | None = None) -> dict[str, Any]:
    """Both tables as a dict (the JSON report); the figures go to ``figures_dir`` when given.

    Material is measured on both windows (the paper's with-lift window first, then the pre-lift one), each
    with objects held out (the headline) and the paper's 80/20 split of episodes. The with-lift
    auto-encoder row uses ``enc_with`` (an auto-encoder trained on that window, as the paper did) or, without
    one, ``enc_pre`` run over the longer window (the LSTM takes any length; it was not trained on the lift,
    and the report says so). ``encoder_names`` (window key -> name, e.g. the checkpoint paths) label them."""
    steps = steps or _Quiet()
    t_start = time.perf_counter()
    for what, part in (("training set", train_pre), ("test set", test_pre)):
        if len(np.unique(part.success)) < 2:
            raise EvalInputError(f"{part.source}: the {what}'s interactions are all "
                                 f"{'successes' if part.success[0] else 'failures'}: stability needs both")
    if len(train_pre) != len(train_with) or not np.array_equal(train_pre.objects, train_with.objects):
        raise EvalInputError(f"{train_with.source}: the with-lift windows are not the pre-lift windows' interactions")
    known = train_pre.material >= 0
    if len(np.unique(train_pre.material[known])) < 2:
        raise EvalInputError(f"{train_pre.source}: fewer than two known materials: no material recognition")
    pre_w, with_w = _windows(enc_pre, enc_with)
    names = {"pre_lift": "the auto-encoder", "with_lift": "the second auto-encoder", **(encoder_names or {})}
    encoders = {
        "pre_lift": f"{names['pre_lift']}, trained on the pre-lift window",
        "with_lift": (f"{names['with_lift']}, trained on the with-lift window" if enc_with is not None else
                      f"{names['pre_lift']}, trained on the pre-lift window, run over the longer window (no "
                      "second auto-encoder given: gws-train features --window lift makes one, as the paper did)"),
    }

    def extractors(encoder: Encoder) -> dict[str, Extractor]:
        return {"autoencoder": EncoderFeatures(encoder),
                "sparse_coding": SparseCodingFeatures(**{"seed": settings.seed, **settings.sparse}),
                "hand_crafted": HandCraftedFeatures()}

    feats_pre, times_pre = _features(extractors(enc_pre), train_pre, [test_pre], steps, "pre-lift window")
    feats_with, times_with = _features(extractors(enc_with or enc_pre), train_with, [test_with], steps,
                                       "with-lift window")
    feats = {"pre_lift": feats_pre, "with_lift": feats_with}
    times = {"pre_lift": times_pre, "with_lift": times_with}
    windows = {"pre_lift": pre_w, "with_lift": with_w}

    # material recognition: both windows, the same splits and folds
    idx_known = np.flatnonzero(known)
    mat = train_pre.take(idx_known)
    tr, te = episode_split(mat.episode, settings.train_fraction, settings.seed)
    folds = object_folds(mat.objects, mat.material, settings.object_folds, settings.seed)
    k = int(folds.max()) + 1
    steps.set_total(step_count(settings, True, k))
    material: dict[str, Any] = {
        "metric": "mean class accuracy (%)", "classes": list(MATERIAL_CLASSES),
        "headline": "held_out_objects",
        "protocol": (f"features learned on the whole training set without labels; classifiers trained on "
                     f"{100 * settings.train_fraction:.0f} % of its episodes' interactions, tested on the rest "
                     "(the paper's protocol: the test episodes' objects are also in training)"),
        "n_train": int(len(tr)), "n": int(len(te)),
        "held_out_objects_protocol": (f"{k} folds of the {len(np.unique(mat.objects))} training objects, every "
                                      "object's interactions in one fold, each material's objects spread over the "
                                      "folds; each fold tested by classifiers trained on the other folds' objects, "
                                      "predictions pooled"),
        "held_out_objects_n": int(len(mat)), "folds": k,
        "fold_objects": [sorted(set(mat.objects[folds == f].tolist())) for f in range(k)],
        "chance": _pct(1.0 / len(np.unique(mat.material))),
        "paired_protocol": ("auto-encoder minus baseline, same classifier, same test items: the difference of "
                            "accuracy (share of items right, %) with a 95 % percentile interval from a bootstrap "
                            f"over objects ({settings.bootstrap} resamples, each object's test items together), "
                            "and the exact McNemar p-value of the discordant items"),
        "windows": {},
    }
    for key in WINDOW_KEYS:
        x = {n: feats[key][n][0][idx_known] for n in FEATURES}
        block = _material_window(mat, x, tr, te, folds, settings, steps, WINDOW_LABELS[key], train_pre.source,
                                 times[key])
        block.update(window=windows[key].describe(), encoder=encoders[key], label=WINDOW_LABELS[key])
        material["windows"][key] = block
    missing = sorted(set(range(len(MATERIAL_CLASSES))) - set(np.unique(mat.material).tolist()))
    material["absent_classes"] = [MATERIAL_CLASSES[i] for i in missing]
    material["objects_per_material"] = {MATERIAL_CLASSES[m]: int(len(np.unique(mat.objects[mat.material == m])))
                                        for m in np.unique(mat.material)}

    # grasp stability; the test objects with a near-twin in training (their figures also without them)
    from gws.sim_backend.object_identity import twinned
    from gws.sim_backend.object_set import load_object_set

    twins = twinned(load_object_set("test"))

    def stability_block(train: Part, test: Part, feats: dict[str, list[np.ndarray]],
                        times: dict[str, dict[str, float]], label: str) -> dict[str, Any]:
        rate = float(test.success.mean())
        block: dict[str, Any] = {"n": int(len(test)), "n_train": int(len(train)),
                                 "majority_rate": _pct(max(rate, 1 - rate)),
                                 "majority_class": "success" if rate >= 0.5 else "failure",
                                 "success_rate": _pct(rate)}
        maj = max(rate, 1 - rate)
        block["majority_ci"] = [_pct(v) for v in wilson(int(round(maj * len(test))), len(test))]
        untwinned = ~np.isin(test.objects, sorted(twins))
        block["no_twins"] = {"n": int(untwinned.sum()), "left_out": sorted(set(test.objects[~untwinned].tolist()))}
        preds: dict[str, dict[str, np.ndarray]] = {}
        for fname in FEATURES:
            x_tr, x_te = feats[fname]
            cell: dict[str, Any] = {"n": int(len(test)), "features": times[fname]}
            for cname in CLASSIFIER_NAMES:
                steps.start(f"stability, {label}, {fname} + {cname}")
                pred, _ = _cell(cname, x_tr, train.success, train.episode, x_te, settings, False, cell)
                steps.advance()
                cell[cname] = _pct(accuracy(test.success, pred))
                cell[f"{cname}_ci"] = [_pct(v) for v in _interval(test.success, pred, "accuracy", settings)]
                if untwinned.any():  # the test objects without a near-twin in training
                    cell[f"{cname}_no_twins"] = _pct(accuracy(test.success[untwinned], pred[untwinned]))
                preds.setdefault(cname, {})[fname] = pred
            block[fname] = cell
        block["paired"] = {c: _paired(test.success, p, test.objects, settings) for c, p in preds.items()}
        return block

    pre = stability_block(train_pre, test_pre, feats_pre, times_pre, "pre-lift")
    with_lift = stability_block(train_with, test_with, feats_with, times_with, "with lift")
    stability: dict[str, Any] = {
        "metric": "accuracy (%)",
        "protocol": "classifiers trained on the whole training set, tested on the test objects' interactions",
        "n": pre["n"], "n_train": pre["n_train"], "majority_rate": pre["majority_rate"],
        "majority_class": pre["majority_class"], "majority_ci": pre["majority_ci"],
        "success_rate": pre["success_rate"], "paired": pre["paired"],
        "window": pre_w.describe(), "with_lift_window": with_w.describe(),
        "encoder": encoders["pre_lift"], "with_lift_encoder": encoders["with_lift"],
        "with_lift": {k: v for k, v in with_lift.items() if k not in FEATURES}, "no_twins": pre["no_twins"],
    }
    for fname in FEATURES:
        stability[fname] = {**pre[fname], "paper": PAPER["stability"][fname], "with_lift": with_lift[fname]}

    report: dict[str, Any] = {
        "command": "gws-eval perception", "created_utc": _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "data": train_pre.source, "test_data": test_pre.source, "seed": settings.seed,
        "train_set": train_pre.describe(), "test_set": test_pre.describe(),
        "window": pre_w.describe(), "with_lift_window": with_w.describe(), "encoders": encoders,
        "intervals": {"accuracy": "95 % Wilson score interval",
                      "mean_class_accuracy": (f"95 % percentile bootstrap over the test interactions "
                                              f"({settings.bootstrap} resamples, seed {settings.seed})"),
                      "paired": material["paired_protocol"],
                      "caveat": ("the cells' intervals treat interactions as independent; interactions of one "
                                 "episode or one object are correlated, so they are optimistic (narrow), most for "
                                 "the held-out-objects column; the paired comparisons resample objects")},
        "classifiers": {"deep": "fully connected (512, 512, 256, 128, 64), ReLU, dropout, cross-entropy, Adam, "
                                "early stopping on 15 % of the training episodes; material: class-weighted",
                        "svm": (("LinearSVC(loss='hinge')" if _svm_solver(settings) == "liblinear" else
                                 "SGDClassifier(loss='hinge', averaged)") + " on standardised features, one-vs-rest, "
                                "C chosen from (0.01, 0.1, 1) on 15 % of the training episodes (the held-out-objects "
                                "folds reuse the C of the 80/20 cell); material: class-weighted")},
        "targets": TARGETS,
        "material": material, "stability": stability,
    }
    if figures_dir is not None and settings.figures:
        steps.start("figures")
        confusions = {key: np.asarray(material["windows"][key]["autoencoder"]["held_out_objects"]["confusion"]["deep"])
                      for key in WINDOW_KEYS}
        report["figures"], report["reconstruction"] = _figures(
            figures_dir, confusions, feats_pre.get("autoencoder"), train_pre, test_pre, enc_pre, settings)
        steps.advance()
    report["timings_s"] = {"total": round(time.perf_counter() - t_start, 2)}
    return report


# --- figures ---------------------------------------------------------------------------------------------
def _reconstruction(enc: Encoder, part: Part, limit: int, seed: int) -> tuple[dict[str, float], np.ndarray]:
    rng = np.random.default_rng(seed)
    idx = np.sort(rng.choice(len(part), min(limit, len(part)), replace=False))
    rec = np.asarray(enc.reconstruct_batch(part.haptics[idx], part.controls[idx], part.lengths[idx]), np.float64)
    err = rec - part.haptics[idx]
    valid = np.arange(part.haptics.shape[1])[None, :] < part.lengths[idx][:, None]
    e = err[valid]
    return ({"rms_n": round(float(np.sqrt(np.mean(e ** 2))), 4),
             "l2_n": round(float(np.mean(np.linalg.norm(e, axis=1))), 4), "interactions": int(len(idx))}, idx)


def _figures(out: Path, confusions: dict[str, np.ndarray], h: list[np.ndarray] | None, train: Part, test: Part,
             enc: Encoder, settings: Settings) -> tuple[dict[str, str], dict[str, Any]]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    files: dict[str, str] = {}
    for key, confusion in confusions.items():
        present = [i for i in range(len(MATERIAL_CLASSES)) if confusion[i].sum() or confusion[:, i].sum()]
        m = confusion[np.ix_(present, present)].astype(np.float64)
        norm = m / np.maximum(m.sum(axis=1, keepdims=True), 1)
        names = [MATERIAL_CLASSES[i].replace("_", " ") for i in present]
        fig, ax = plt.subplots(figsize=(6.4, 5.4))
        im = ax.imshow(norm, cmap="Blues", vmin=0, vmax=1)
        for i in range(len(present)):
            for j in range(len(present)):
                ax.text(j, i, f"{100 * norm[i, j]:.0f}\n({int(m[i, j])})", ha="center", va="center", fontsize=7,
                        color="white" if norm[i, j] > 0.6 else "black")
        ax.set_xticks(range(len(present)), names, rotation=40, ha="right", fontsize=8)
        ax.set_yticks(range(len(present)), names, fontsize=8)
        ax.set_xlabel("predicted")
        ax.set_ylabel("true")
        ax.set_title(f"material, {WINDOW_LABELS[key]}, objects held out, auto-encoder + deep network:\n"
                     "% of the true class (count)", fontsize=9)
        fig.colorbar(im, ax=ax, fraction=0.046)
        files[f"confusion_{key}"] = _save(fig, out / f"material_confusion_{key}.png")
    if h is not None:
        x = h[0]
        rng = np.random.default_rng(settings.seed)
        idx = np.sort(rng.choice(len(x), min(1500, len(x)), replace=False))
        emb, how = _embed(x[idx], settings)
        fig, axes = plt.subplots(1, 2, figsize=(11, 4.8))
        ok = train.success[idx] == 1
        axes[0].scatter(emb[~ok, 0], emb[~ok, 1], s=4, c="tab:red", label="failure", alpha=0.6)
        axes[0].scatter(emb[ok, 0], emb[ok, 1], s=4, c="tab:blue", label="success", alpha=0.6)
        axes[0].legend(markerscale=3, fontsize=8)
        axes[0].set_title("H coloured by grasp outcome", fontsize=9)
        cmap = plt.get_cmap("tab10")
        for m in np.unique(train.material[idx]):
            sel = train.material[idx] == m
            name = MATERIAL_CLASSES[m].replace("_", " ") if m >= 0 else "unknown"
            axes[1].scatter(emb[sel, 0], emb[sel, 1], s=4, color=cmap(int(m) % 10), label=name, alpha=0.6)
        axes[1].legend(markerscale=3, fontsize=7)
        axes[1].set_title("H coloured by material", fontsize=9)
        for ax in axes:
            ax.set_xticks([])
            ax.set_yticks([])
        fig.suptitle(f"{how} of the auto-encoder's H, {len(idx)} training interactions (pre-lift window)", fontsize=10)
        files["embedding"] = _save(fig, out / "features_embedding.png")
    recon: dict[str, Any] = {
        "definition": "rms_n: root mean squared error over valid (step, channel); l2_n: mean over valid steps of "
                      "the 12-D error's Euclidean norm (the paper's 0.81 train / 1.1 held-out), newtons",
        "train": _reconstruction(enc, train, 2000, settings.seed)[0],
        "test": _reconstruction(enc, test, 2000, settings.seed)[0],
    }
    picks = _examples(test, settings.seed)
    if len(picks):
        rec = np.asarray(enc.reconstruct_batch(test.haptics[picks], test.controls[picks], test.lengths[picks]))
        fig, axes = plt.subplots(len(picks), 3, figsize=(11, 2.1 * len(picks)), squeeze=False)
        for r, i in enumerate(picks):
            n = int(test.lengths[i])
            t = np.arange(n) / test.rate_hz
            for c, finger in enumerate("ABC"):
                ax = axes[r, c]
                ax.plot(t, test.haptics[i, :n, 4 * c], color="k", lw=1.0, label="measured F")
                ax.plot(t, rec[r, :n, 4 * c], color="tab:orange", lw=1.0, ls="--", label="reconstructed F")
                ax.set_title(f"{test.objects[i]}, {'success' if test.success[i] else 'failure'}: finger {finger}",
                             fontsize=8)
                ax.tick_params(labelsize=7)
                if r == len(picks) - 1:
                    ax.set_xlabel("s from the window's start", fontsize=8)
                if c == 0:
                    ax.set_ylabel("N", fontsize=8)
        axes[0, 0].legend(fontsize=7)
        fig.suptitle("auto-encoder reconstruction of test interactions (force magnitudes)", fontsize=10)
        files["reconstruction"] = _save(fig, out / "reconstruction.png")
    return files, recon


def _examples(part: Part, seed: int, per_class: int = 2) -> np.ndarray:
    rng = np.random.default_rng(seed)
    picks = []
    for label in (1, 0):
        cand = np.flatnonzero(part.success == label)
        if len(cand):
            picks += rng.choice(cand, min(per_class, len(cand)), replace=False).tolist()
    return np.asarray(sorted(picks), np.int64)


def _embed(x: np.ndarray, settings: Settings) -> tuple[np.ndarray, str]:
    from sklearn.decomposition import PCA

    xs = (x - x.mean(axis=0)) / np.where(x.std(axis=0) > 1e-8, x.std(axis=0), 1.0)
    if settings.embedding == "pca" or len(x) < 10:
        return PCA(n_components=2, random_state=settings.seed).fit_transform(xs), "PCA"
    from sklearn.manifold import TSNE

    if xs.shape[1] > 50:
        xs = PCA(n_components=50, random_state=settings.seed).fit_transform(xs)
    perplexity = float(min(30.0, (len(x) - 1) / 3.0))
    return TSNE(n_components=2, init="pca", perplexity=perplexity, random_state=settings.seed).fit_transform(xs), \
        "t-SNE"


def _save(fig: Any, path: Path) -> str:
    import matplotlib.pyplot as plt

    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path.name


# --- the report ------------------------------------------------------------------------------------------
def _fmt(cell: dict[str, Any], key: str) -> str:
    if key not in cell:
        return "–"
    lo, hi = cell[f"{key}_ci"]
    return f"{cell[key]:.2f} [{lo:.1f}, {hi:.1f}]"


def _paired_lines(paired: dict[str, Any], title: str) -> list[str]:
    """The auto-encoder-vs-baseline rows of one protocol as a Markdown table."""
    rows = [(c, base, d) for c, by in paired.items() for base, d in by.items()]
    if not rows:
        return []
    lines = [f"{title}:", "", "| classifier | auto-encoder vs | difference, points [95 % CI] | items only the "
             "auto-encoder / only the baseline got right | McNemar p |", "|---|---|---:|---:|---:|"]
    for c, base, d in rows:
        lo, hi = d["ci"]
        lines.append(f"| {CLASSIFIER_LABELS[c]} | {FEATURE_LABELS[base]} | {d['difference']:+.2f} [{lo:+.1f}, "
                     f"{hi:+.1f}] | {d['autoencoder_only']} / {d['baseline_only']} | {d['mcnemar_p']:.3g} |")
    return lines + [""]


def _confusion_lines(matrix: list[list[int]]) -> list[str]:
    m = np.asarray(matrix)
    present = [i for i in range(len(MATERIAL_CLASSES)) if m[i].sum() or m[:, i].sum()]
    names = [MATERIAL_CLASSES[i].replace("_", " ") for i in present]
    lines = ["| true \\ predicted | " + " | ".join(names) + " |", "|---|" + "---:|" * len(present)]
    for i, name in zip(present, names, strict=True):
        lines.append(f"| {name} | " + " | ".join(str(int(m[i, j])) for j in present) + " |")
    return lines


def markdown(report: dict[str, Any]) -> str:
    """REPORT.md: both tables in the paper's layout, ours beside the paper's numbers."""
    m, s = report["material"], report["stability"]
    lines = [
        "# Perception: the paper's tables (`gws-eval perception`)", "",
        f"Training set {report['train_set']}.  ",
        f"Test set {report['test_set']}.  ",
        f"Windows: {report['window']} (pre-lift); {report['with_lift_window']} (with lift).  ",
        f"Auto-encoders: pre-lift window: {report['encoders']['pre_lift']}; with-lift window: "
        f"{report['encoders']['with_lift']}.  ",
        f"Seed {report['seed']}; written {report['created_utc']} in {report['timings_s']['total']:.0f} s.", "",
        f"Each of our cells: the value and its 95 % interval [low, high]: {report['intervals']['accuracy']} for an "
        f"accuracy, {report['intervals']['mean_class_accuracy']} for a mean class accuracy. Caveat: "
        f"{report['intervals']['caveat']}. Paired comparisons: {report['intervals']['paired']}.", "",
        "## Material recognition (7 classes, mean class accuracy, %)", "",
        f"Headline: objects held out, {m['held_out_objects_protocol']} (n = {m['held_out_objects_n']}). Beside it "
        f"the paper's protocol: {m['protocol']} (n = {m['n']} test interactions). Chance: {m['chance']:.2f} %.", "",
    ]
    for key in WINDOW_KEYS:
        w = m["windows"][key]
        lines += [f"### {w['label'][0].upper()}{w['label'][1:]}: {w['window']}", "",
                  f"Auto-encoder row: {w['encoder']}.", "",
                  "| Feature type | Deep network: objects held out | 80/20 | paper (80/20) | SVM: objects held out | "
                  "80/20 | paper (80/20) |",
                  "|---|---:|---:|---:|---:|---:|---:|"]
        for f in FEATURES:
            if f not in w:
                continue
            r = w[f]
            lines.append(f"| {FEATURE_LABELS[f]} | {_fmt(r['held_out_objects'], 'deep')} | {_fmt(r, 'deep')} | "
                         f"{r['paper']['deep']:.2f} | {_fmt(r['held_out_objects'], 'svm')} | {_fmt(r, 'svm')} | "
                         f"{r['paper']['svm']:.2f} |")
        lines.append("")
        lines += _paired_lines(w["paired"]["held_out_objects"], "Auto-encoder against each baseline, objects held out")
        lines += _paired_lines(w["paired"]["split_80_20"], "The same, 80/20 split")
        if "autoencoder" in w:
            lines += ["Confusion matrix, auto-encoder + deep network, objects held out (counts; rows: true):", ""]
            lines += _confusion_lines(w["autoencoder"]["held_out_objects"]["confusion"]["deep"]) + [""]
    if m.get("absent_classes"):
        lines += [f"Materials absent from the training set: {', '.join(m['absent_classes'])}.", ""]
    lines += ["Objects per material in the training set: "
              + ", ".join(f"{k.replace('_', ' ')} {v}" for k, v in m["objects_per_material"].items()) + ".", ""]
    lines += [
        "## Grasp stability (binary accuracy, %)", "",
        f"{s['protocol'][0].upper()}{s['protocol'][1:]} (n = {s['n']} test interactions, {s['n_train']} training). "
        f"Pre-lift: {s['window']}, what the robot knows before it lifts. With lift: {s['with_lift_window']}; the "
        "window sees whether the object falls, so that column is outcome **detection**, not prediction.", "",
        "| Feature type | Deep network: paper | ours, pre-lift | ours, with lift (detection) | SVM: paper | "
        "ours, pre-lift | ours, with lift (detection) |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for f in FEATURES:
        r = s[f]
        w = r["with_lift"]
        lines.append(f"| {FEATURE_LABELS[f]} | {r['paper']['deep']:.2f} | {_fmt(r, 'deep')} | {_fmt(w, 'deep')} | "
                     f"{r['paper']['svm']:.2f} | {_fmt(r, 'svm')} | {_fmt(w, 'svm')} |")
    lo, hi = s["majority_ci"]
    wl = s["with_lift"]
    lines.append(f"| Majority class (always {s['majority_class']}) | – | {s['majority_rate']:.2f} [{lo:.1f}, {hi:.1f}] "
                 f"| {wl['majority_rate']:.2f} | – | {s['majority_rate']:.2f} | {wl['majority_rate']:.2f} |")
    nt = s.get("no_twins")
    if nt and nt["left_out"]:
        lines += ["", "Pre-lift, without the test objects that have a near-twin in training "
                  f"({', '.join(nt['left_out'])}; n = {nt['n']}): " + "; ".join(
                      f"{FEATURE_LABELS[f]} {s[f]['deep_no_twins']:.2f} deep, {s[f]['svm_no_twins']:.2f} SVM"
                      for f in FEATURES if "deep_no_twins" in s[f]) + "."]
    lines += ["", f"Auto-encoder rows: pre-lift {s['encoder']}; with lift {s['with_lift_encoder']}.", ""]
    lines += _paired_lines(s.get("paired", {}), "Auto-encoder against each baseline, pre-lift (paired over the "
                           "test objects)")
    lines += _paired_lines(s["with_lift"].get("paired", {}), "The same, with lift (detection)")
    lines += ["", f"Targets (issue 12): auto-encoder material >= {report['targets']['material']:.0f} %, pre-lift "
              f"stability >= {report['targets']['stability']:.0f} %.", ""]
    lines += ["## Classifiers and features", ""]
    lines += [f"- {CLASSIFIER_LABELS[k]}: {v}." for k, v in report["classifiers"].items()]
    lines += ["", "| features | window | dim | fit (s) | transform (s) | ms per interaction |",
              "|---|---|---:|---:|---:|---:|"]
    for f in FEATURES:
        for label, key in (("pre-lift", "pre_lift"), ("with lift", "with_lift")):
            cell = m["windows"][key].get(f, {}).get("features")
            if cell:
                lines.append(f"| {FEATURE_LABELS[f]} | {label} | {cell['dim']} | {cell['fit_s']:.1f} | "
                             f"{cell['transform_s']:.1f} | {cell['transform_ms_per_interaction']:.3f} |")
    if "reconstruction" in report:
        r = report["reconstruction"]
        lines += ["", f"Auto-encoder reconstruction error (L2, N; the paper: 0.81 train / 1.1 held-out): training "
                  f"set {r['train']['l2_n']:.3f} (RMS {r['train']['rms_n']:.3f}), test set {r['test']['l2_n']:.3f} "
                  f"(RMS {r['test']['rms_n']:.3f}), over up to 2,000 interactions each."]
    if report.get("figures"):
        lines += ["", "## Figures", ""]
        titles = {"confusion_with_lift": "Material confusion matrix, the paper's window with the lift (auto-encoder "
                                         "+ deep network, objects held out)",
                  "confusion_pre_lift": "Material confusion matrix, pre-lift window (auto-encoder + deep network, "
                                        "objects held out)",
                  "embedding": "H, coloured by grasp outcome and by material",
                  "reconstruction": "Reconstruction of test interactions"}
        for key, name in report["figures"].items():
            lines += [f"{titles.get(key, key)}:", "", f"![{key}]({name})", ""]
    return "\n".join(lines).rstrip() + "\n"


# --- the command -----------------------------------------------------------------------------------------
def _load_encoder(path: Path) -> Any:
    if not path.is_dir():
        raise EvalInputError(f"{path}: no such checkpoint folder")
    from gws.models.encoder import FeatureEncoder

    return FeatureEncoder.load(path)


def perception_main(args: argparse.Namespace, console: Console, err: Console) -> int:
    from gws.models.checkpoint import CheckpointError

    settings = Settings(seed=args.seed, object_folds=args.object_folds, bootstrap=args.bootstrap,
                        embedding=args.embedding, figures=not args.no_figures, threads=args.threads)
    if args.epochs is not None:
        settings.deep["epochs"] = args.epochs
    settings.svm["solver"] = args.svm_solver
    try:
        if args.object_folds < 2 or args.bootstrap < 10 or args.threads < 1:
            raise EvalInputError(f"--object-folds {args.object_folds} (expected >= 2), --bootstrap {args.bootstrap} "
                                 f"(>= 10), --threads {args.threads} (>= 1)")
        import torch

        torch.set_num_threads(settings.threads)
        enc_pre = _load_encoder(args.features)
        enc_with = _load_encoder(args.features_with_lift) if args.features_with_lift else None
        pre_w, with_w = _windows(enc_pre, enc_with)
        console.print(f"gws-eval perception: features {args.features} ({pre_w.describe()})"
                      + (f", with lift {args.features_with_lift} ({with_w.describe()})" if enc_with else
                         f"; with lift ({with_w.describe()}) encoded by the same auto-encoder (no "
                         "--features-with-lift)"), highlight=False, markup=False)
        t0 = time.perf_counter()
        train_pre, test_pre = load_part(args.data, pre_w), load_part(args.test_data, pre_w)
        train_with, test_with = load_part(args.data, with_w), load_part(args.test_data, with_w)
        data_rate = train_pre.rate_hz * int(pre_w.downsample)
        for enc, path in ((enc_pre, args.features), (enc_with, args.features_with_lift)):
            if enc is not None and abs(float(enc.rate_hz) - data_rate) > 0.01 * data_rate:
                raise EvalInputError(f"{path}: trained on data sampled at {float(enc.rate_hz):g} Hz, {args.data} is "
                                     f"sampled at {data_rate:g} Hz")
        console.print(f"  loaded in {time.perf_counter() - t0:.0f} s: {train_pre.describe()}; {test_pre.describe()}",
                      highlight=False, markup=False)
        overlap = sorted(set(train_pre.objects) & set(test_pre.objects))
        if overlap:
            console.print(f"  [yellow]warning[/yellow]: the test set holds training objects ({', '.join(overlap)})",
                          highlight=False)
        live = console.is_terminal and not args.plain
        out = Path(args.out)
        with Steps(console, step_count(settings, enc_with is not None), live) as steps:
            report = evaluate(train_pre, test_pre, train_with, test_with, enc_pre, enc_with, settings, steps,
                              figures_dir=out.parent,
                              encoder_names={"pre_lift": str(args.features),
                                             "with_lift": str(args.features_with_lift or args.features)})
    except KeyboardInterrupt:
        err.print("gws-eval: interrupted", highlight=False)
        return 130
    except (EvalInputError, RecordError, CheckpointError) as e:
        err.print(f"gws-eval: {e}", markup=False, highlight=False)
        return 2
    report["features"] = str(args.features)
    report["features_with_lift"] = str(args.features_with_lift) if args.features_with_lift else None
    if args.report:
        write_json(args.report, report)
    with replacing(out) as tmp:
        tmp.write_text(markdown(report))
    m, s = report["material"], report["stability"]
    ae = m["windows"]["with_lift"]["autoencoder"]
    console.print(f"gws-eval perception: material (mean class accuracy, with-lift window) AE deep objects held out "
                  f"{ae['held_out_objects']['deep']:.1f} % (80/20 {ae['deep']:.1f} %) / svm "
                  f"{ae['held_out_objects']['svm']:.1f} % (80/20 {ae['svm']:.1f} %) (paper, 80/20: 42.86 / 40.68); "
                  f"stability pre-lift AE deep "
                  f"{s['autoencoder']['deep']:.1f} % / svm {s['autoencoder']['svm']:.1f} % (majority "
                  f"{s['majority_rate']:.1f} %; paper 85.92 / 84.50); wrote {out}"
                  + (f" and {args.report}" if args.report else ""), highlight=False, markup=False)
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="gws-eval", description=__doc__.split("\n\n")[0].replace("``", ""))
    sub = ap.add_subparsers(dest="command", required=True)
    p = sub.add_parser("perception", help="the material and stability tables (3 features x 2 classifiers)")
    p.add_argument("--data", type=Path, required=True, help="the training dataset (gws-collect --out DIR)")
    p.add_argument("--test-data", type=Path, required=True,
                   help="the test objects' dataset (gws-collect --protocol test --out DIR2)")
    p.add_argument("--features", type=Path, required=True, help="the auto-encoder checkpoint (gws-train features)")
    p.add_argument("--features-with-lift", type=Path, metavar="CKPT_DIR2",
                   help="an auto-encoder checkpoint of the with-lift window (gws-train features --window lift; "
                        "without it the --features encoder runs over that window, as the report says)")
    p.add_argument("--report", type=Path, metavar="FILE.json", help="the tables as JSON")
    p.add_argument("--out", type=Path, required=True, metavar="REPORT.md",
                   help="the report (Markdown); the PNGs go beside it")
    p.add_argument("--seed", type=non_negative_int, default=0, help="splits, classifiers, bootstrap (default 0)")
    p.add_argument("--object-folds", type=int, default=5, help="folds of the held-out-objects column (default 5)")
    p.add_argument("--bootstrap", type=int, default=1000, help="bootstrap resamples (default 1000)")
    p.add_argument("--epochs", type=int, help="at most this many epochs of the deep network (default 200)")
    p.add_argument("--svm-solver", choices=("liblinear", "sgd"), default="liblinear",
                   help="the SVM's solver: LinearSVC (default) or SGD on the same hinge objective (faster)")
    p.add_argument("--embedding", choices=("tsne", "pca"), default="tsne", help="the plot of H (default tsne)")
    p.add_argument("--threads", type=int, default=1,
                   help="torch CPU threads (default 1: on a machine whose other cores are busy, more are slower)")
    p.add_argument("--no-figures", action="store_true", help="no PNGs")
    p.add_argument("--plain", action="store_true", help="no progress bar (also when stdout is not a terminal)")
    from gws.app.eval_grasping import add_parser, grasping_main

    add_parser(sub)
    args = ap.parse_args(argv)
    console, err = make_console(), make_console(stderr=True)
    if args.command == "grasping":
        return grasping_main(args, console, err, list(sys.argv[1:] if argv is None else argv))
    return perception_main(args, console, err)


if __name__ == "__main__":
    sys.exit(main())
