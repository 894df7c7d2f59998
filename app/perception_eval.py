"""The perception evaluation (``gws-eval perception``): the paper's two perception tables as data, ours beside
the paper's numbers.

:func:`evaluate_perception` takes the loaded datasets (:mod:`gws.app.perception_data`), the auto-encoders
and the :class:`Settings` and returns the report (the JSON of ``--report``); it prints nothing and writes
no file, so that the command (:mod:`gws.app.eval`) and a Python caller get the same: a callback hears of
its progress, and the figures are drawn by a writer handed in (:func:`gws.app.perception_report.write_figures`).

It compares three haptic feature types (the auto-encoder's latent H from the checkpoint, sparse coding on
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
test interactions (PNGs next to REPORT.md: :mod:`gws.app.perception_report`).
"""

from __future__ import annotations

import datetime as _dt
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gws.app.perception_data import (
    Encoder,
    EncoderFeatures,
    EvalInputError,
    Extractor,
    Part,
    episode_split,
    object_folds,
    windows_of,
)
from gws.app.stats import wilson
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
CLASSIFIER_NAMES = ("deep", "svm")
PAPER = {
    "material": {"autoencoder": {"deep": 42.86, "svm": 40.68}, "sparse_coding": {"deep": 36.35, "svm": 35.93},
                 "hand_crafted": {"deep": 33.50, "svm": 33.66}},
    "stability": {"autoencoder": {"deep": 85.92, "svm": 84.50}, "sparse_coding": {"deep": 81.37, "svm": 80.12},
                  "hand_crafted": {"deep": 82.54, "svm": 82.66}},
}
"""The paper's Tables I and II (docs/method.md#results), in percent."""
TARGETS = {"material": 65.0, "stability": 93.0}
"""Issue 12's targets for the auto-encoder's features: material >= 65 %, pre-lift stability >= 93 %."""


WINDOW_KEYS = ("with_lift", "pre_lift")
"""The material table's windows, the paper's first: the paper's material task is passive (no decision
follows it), so its window may hold the lift; stability keeps the pre-lift rule as its headline."""
WINDOW_LABELS = {"with_lift": "paper's window, with the lift", "pre_lift": "pre-lift window"}
BASELINES = ("sparse_coding", "hand_crafted")
"""The features the auto-encoder is compared with, pair by pair (same classifier, same test items)."""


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
    """torch CPU threads of the deep network (the command also sets the process's, which the encoder uses)."""


Progress = Callable[[str, int, int], None]
"""Told as each step of :func:`evaluate_perception` starts: what it does, the steps done before it and the
steps in all (:func:`step_count`; the total is made exact once the object folds are known)."""


class _Steps:
    """Counts the steps for a :data:`Progress` callback (none: nobody is told)."""

    def __init__(self, progress: Progress | None, total: int) -> None:
        self.progress, self.total, self.done = progress, total, 0

    def start(self, what: str) -> None:
        if self.progress is not None:
            self.progress(what, self.done, self.total)

    def advance(self) -> None:
        self.done += 1


@dataclass(frozen=True)
class FigureInputs:
    """What the figures are drawn from: handed to the ``figures`` writer of :func:`evaluate_perception`."""

    confusions: dict[str, np.ndarray]
    """Window key -> the material confusion matrix of the auto-encoder + deep network, objects held out."""
    h: list[np.ndarray] | None
    """The pre-lift auto-encoder's H of the training and the test interactions."""
    train: Part
    test: Part
    encoder: Encoder
    """The pre-lift auto-encoder (its reconstruction of a few test interactions)."""
    settings: Settings


FigureWriter = Callable[[FigureInputs], dict[str, str]]
"""Draws the figures, returns their file names by key (e.g. ``functools.partial(write_figures, folder)``
of :mod:`gws.app.perception_report`)."""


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


def _features(extractors: dict[str, Extractor], train: Part, tests: Sequence[Part], steps: _Steps,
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


def step_count(settings: Settings, folds: int | None = None) -> int:
    """The steps of :func:`evaluate_perception` (``folds``: the object folds it makes, default
    ``settings.object_folds``). Both windows have all three feature types (the with-lift auto-encoder row
    without a second checkpoint is the pre-lift encoder's), so a second auto-encoder adds no step."""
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
                     settings: Settings, steps: _Steps, label: str, source: str,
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


def evaluate_perception(train_pre: Part, test_pre: Part, train_with: Part, test_with: Part, enc_pre: Encoder,
                        enc_with: Encoder | None, settings: Settings, *, progress: Progress | None = None,
                        encoder_names: dict[str, str] | None = None,
                        figures: FigureWriter | None = None) -> dict[str, Any]:
    """Both tables as a dict: the JSON report, less the checkpoints' paths the command adds. Nothing is
    printed and no file written; ``progress`` hears of each step. With ``figures`` (and ``settings.figures``)
    the report also names the figures it drew and gives the auto-encoder's reconstruction error.

    Material is measured on both windows (the paper's with-lift window first, then the pre-lift one), each
    with objects held out (the headline) and the paper's 80/20 split of episodes. The with-lift
    auto-encoder row uses ``enc_with`` (an auto-encoder trained on that window, as the paper did) or, without
    one, ``enc_pre`` run over the longer window (the LSTM takes any length; it was not trained on the lift,
    and the report says so). ``encoder_names`` (window key -> name, e.g. the checkpoint paths) label them."""
    steps = _Steps(progress, step_count(settings))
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
    pre_w, with_w = windows_of(enc_pre, enc_with)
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
    steps.total = step_count(settings, k)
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
    if figures is not None and settings.figures:
        steps.start("figures")
        confusions = {key: np.asarray(material["windows"][key]["autoencoder"]["held_out_objects"]["confusion"]["deep"])
                      for key in WINDOW_KEYS}
        report["figures"] = figures(FigureInputs(confusions, feats_pre.get("autoencoder"), train_pre, test_pre,
                                                 enc_pre, settings))
        report["reconstruction"] = reconstruction(enc_pre, train_pre, test_pre, settings.seed)
        steps.advance()
    report["timings_s"] = {"total": round(time.perf_counter() - t_start, 2)}
    return report


def _reconstruction(enc: Encoder, part: Part, limit: int, seed: int) -> tuple[dict[str, float], np.ndarray]:
    rng = np.random.default_rng(seed)
    idx = np.sort(rng.choice(len(part), min(limit, len(part)), replace=False))
    rec = np.asarray(enc.reconstruct_batch(part.haptics[idx], part.controls[idx], part.lengths[idx]), np.float64)
    err = rec - part.haptics[idx]
    valid = np.arange(part.haptics.shape[1])[None, :] < part.lengths[idx][:, None]
    e = err[valid]
    return ({"rms_n": round(float(np.sqrt(np.mean(e ** 2))), 4),
             "l2_n": round(float(np.mean(np.linalg.norm(e, axis=1))), 4), "interactions": int(len(idx))}, idx)


def reconstruction(enc: Encoder, train: Part, test: Part, seed: int) -> dict[str, Any]:
    """The auto-encoder's reconstruction error on (up to 2,000 of) the training and the test interactions."""
    return {
        "definition": "rms_n: root mean squared error over valid (step, channel); l2_n: mean over valid steps of "
                      "the 12-D error's Euclidean norm (the paper's 0.81 train / 1.1 held-out), newtons",
        "train": _reconstruction(enc, train, 2000, seed)[0],
        "test": _reconstruction(enc, test, 2000, seed)[0],
    }
