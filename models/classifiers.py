"""The two classifiers of the paper's perception tables: a 5-layer fully connected network trained with
cross-entropy, and a linear SVM trained with the hinge loss (docs/method.md#haptic-features).

Both take features ``X`` (N, D) and integer labels ``y`` (N,) (any K >= 2 classes: the 7 materials, or
success 0/1), standardise the features with the statistics of the data they are fitted on, and answer
``predict(X)`` with labels of ``y``'s set. ``groups`` (N,), optional, keeps each group (an episode: an
initial grasp and its re-grasps) on one side of the validation split they make from the training data.
Beside them, the tables' scores (accuracy, mean class accuracy, confusion matrix) and their 95 % intervals
(Wilson's for a proportion, a seeded percentile bootstrap for any score).
"""

from __future__ import annotations

import contextlib
import warnings
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np


def validation_split(y: np.ndarray, fraction: float, seed: int,
                     groups: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(fit, validation) indices: about ``fraction`` of the samples for validation, of each class (of each
    group's first label, with ``groups``) as far as it has at least two samples (groups), drawn with ``seed``."""
    y = np.asarray(y)
    if fraction <= 0:
        return np.arange(len(y)), np.arange(0)
    g = np.arange(len(y)) if groups is None else np.asarray(groups)
    uniq, first = np.unique(g, return_index=True)
    rng = np.random.default_rng(seed)
    val_groups = []
    for label in np.unique(y[first]):
        members = uniq[y[first] == label]
        k = int(round(fraction * len(members)))
        if len(members) >= 2:
            val_groups.extend(rng.choice(members, max(1, k), replace=False).tolist())
    mask = np.isin(g, val_groups)
    return np.flatnonzero(~mask), np.flatnonzero(mask)


@dataclass
class _Scaler:
    mean: np.ndarray
    std: np.ndarray

    @classmethod
    def of(cls, x: np.ndarray) -> _Scaler:
        std = x.std(axis=0)
        return cls(x.mean(axis=0), np.where(std > 1e-8, std, 1.0))

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return ((x - self.mean) / self.std).astype(np.float32)


def _labels(y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    classes, codes = np.unique(np.asarray(y), return_inverse=True)
    if len(classes) < 2:
        raise ValueError(f"labels of one class only ({classes.tolist()}): a classifier needs at least two")
    return classes, codes


def _features(x: np.ndarray, dim: int | None = None) -> np.ndarray:
    x = np.asarray(x, np.float32)
    if x.ndim != 2 or (dim is not None and x.shape[1] != dim):
        raise ValueError(f"features of shape {x.shape}: expected (N, {dim if dim is not None else 'D'})")
    if not np.isfinite(x).all():
        raise ValueError("features hold NaN or infinite values")
    return x


@contextlib.contextmanager
def _threads(n: int) -> Iterator[None]:
    """torch's intra-op threads set to ``n`` inside the block, restored after."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(int(n))
    try:
        yield
    finally:
        torch.set_num_threads(before)


# --- the deep network ------------------------------------------------------------------------------------
@dataclass
class DeepClassifier:
    """Fully connected layers of ``hidden`` units (the paper's 512, 512, 256, 128, 64) with ReLU and
    ``dropout``, then K outputs, trained with cross-entropy (class-weighted with ``balanced``) by Adam on the
    standardised features, in batches of ``batch`` (fewer on small data: at least 8 updates an epoch).
    ``validation`` of the training data (by group) is held back; training stops when its loss has not
    improved for ``patience`` epochs, and the weights of the best validation epoch are kept. Seeded: the
    same data, seed and ``threads`` give the same weights on CPU."""

    hidden: tuple[int, ...] = (512, 512, 256, 128, 64)
    epochs: int = 200
    batch: int = 128
    lr: float = 1e-3
    weight_decay: float = 1e-4
    dropout: float = 0.2
    validation: float = 0.15
    patience: int = 15
    balanced: bool = False
    seed: int = 0
    threads: int = 1
    """torch CPU threads while fitting and predicting (fixed: the weights do not depend on the machine's cores;
    one thread is also the fastest for nets this small on a shared machine)."""
    history: list[tuple[float, float]] = field(default_factory=list, init=False)
    """(training loss, validation loss) per epoch."""
    best_epoch: int = field(default=-1, init=False)

    def _net(self, d_in: int, k: int):  # type: ignore[no-untyped-def]
        import torch.nn as nn

        layers: list[nn.Module] = []
        for width in self.hidden:
            layers += [nn.Linear(d_in, width), nn.ReLU()]
            if self.dropout > 0:
                layers.append(nn.Dropout(self.dropout))
            d_in = width
        layers.append(nn.Linear(d_in, k))
        return nn.Sequential(*layers)

    def fit(self, X: np.ndarray, y: np.ndarray, groups: np.ndarray | None = None) -> DeepClassifier:
        with _threads(self.threads):
            return self._fit(X, y, groups)

    def _fit(self, X: np.ndarray, y: np.ndarray, groups: np.ndarray | None) -> DeepClassifier:
        import torch
        import torch.nn.functional as F

        x = _features(X)
        self.classes_, codes = _labels(y)
        k = len(self.classes_)
        fit_i, val_i = validation_split(codes, self.validation, self.seed, groups)
        if len(val_i) == 0:  # too few samples to hold any back: no early stopping
            fit_i = val_i = np.arange(len(codes))
        self.scaler_ = _Scaler.of(x[fit_i])
        xs = torch.from_numpy(self.scaler_(x))
        ys = torch.from_numpy(codes.astype(np.int64))
        weight = None
        if self.balanced:
            counts = np.bincount(codes[fit_i], minlength=k).astype(np.float64)
            weight = torch.tensor(len(fit_i) / (k * np.maximum(counts, 1.0)), dtype=torch.float32)
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(self.seed)
            net = self._net(x.shape[1], k)
            opt = torch.optim.Adam(net.parameters(), lr=self.lr, weight_decay=self.weight_decay)
            rng = np.random.default_rng(self.seed)
            best, best_state, wait = np.inf, None, 0
            self.history = []
            xv, yv = xs[val_i], ys[val_i]
            batch = max(8, min(self.batch, len(fit_i) // 8))  # at least 8 updates an epoch on small data
            for epoch in range(self.epochs):
                net.train()
                order = rng.permutation(fit_i)
                total = 0.0
                for s in range(0, len(order), batch):
                    b = torch.from_numpy(order[s:s + batch])
                    loss = F.cross_entropy(net(xs[b]), ys[b], weight=weight)
                    opt.zero_grad()
                    loss.backward()
                    opt.step()
                    total += float(loss.detach()) * len(b)
                net.eval()
                with torch.no_grad():
                    val = float(F.cross_entropy(net(xv), yv, weight=weight))
                self.history.append((total / len(order), val))
                if val < best - 1e-6:
                    best, wait, self.best_epoch = val, 0, epoch
                    best_state = {n: t.detach().clone() for n, t in net.state_dict().items()}
                else:
                    wait += 1
                    if wait >= self.patience:
                        break
        assert best_state is not None
        net.load_state_dict(best_state)
        net.eval()
        self.net_ = net
        return self

    def predict_proba(self, X: np.ndarray) -> np.ndarray:
        """(N, K) class probabilities, columns in the order of ``classes_``."""
        import torch

        x = _features(X, self.scaler_.mean.shape[0])
        with _threads(self.threads), torch.no_grad():
            return torch.softmax(self.net_(torch.from_numpy(self.scaler_(x))), dim=1).numpy()

    def predict(self, X: np.ndarray) -> np.ndarray:
        return self.classes_[self.predict_proba(X).argmax(axis=1)]


# --- the linear SVM --------------------------------------------------------------------------------------
@dataclass
class LinearSVM:
    """A linear SVM with the hinge loss on the standardised features: the L2-regularised primal
    0.5 |w|^2 + C sum_i max(0, 1 - y_i (w x_i + b)), one-vs-rest for K > 2. ``solver`` "liblinear" is
    scikit-learn's LinearSVC(loss="hinge") (dual coordinate descent, at most ``max_iter`` passes;
    ``converged`` says whether it got there); "sgd" is SGDClassifier(loss="hinge") with averaging, the same
    objective (alpha = 1 / (C n)) by stochastic gradient, much faster on thousands of samples with hundreds of
    features. ``C`` is a number, or candidates of which the one with the best validation score (accuracy;
    mean class accuracy with ``balanced``) on ``validation`` of the training data (by group) is taken before
    refitting on all of it (``chosen_C``). ``balanced`` weights the classes inversely to their counts."""

    C: float | tuple[float, ...] = (0.01, 0.1, 1.0)
    balanced: bool = False
    solver: str = "liblinear"
    validation: float = 0.15
    max_iter: int = 1000
    seed: int = 0
    converged: bool = field(default=True, init=False)
    chosen_C: float = field(default=float("nan"), init=False)

    def __post_init__(self) -> None:
        if self.solver not in ("liblinear", "sgd"):
            raise ValueError(f"solver={self.solver!r}: expected 'liblinear' or 'sgd'")

    def _svm(self, c: float, n: int):  # type: ignore[no-untyped-def]
        weight = "balanced" if self.balanced else None
        if self.solver == "sgd":
            from sklearn.linear_model import SGDClassifier

            return SGDClassifier(loss="hinge", penalty="l2", alpha=1.0 / (c * max(n, 1)), average=True,
                                 max_iter=self.max_iter, tol=1e-4, class_weight=weight, random_state=self.seed)
        from sklearn.svm import LinearSVC

        return LinearSVC(loss="hinge", dual=True, C=c, class_weight=weight, max_iter=self.max_iter,
                         random_state=self.seed)

    def _fit_one(self, x: np.ndarray, y: np.ndarray, c: float):  # type: ignore[no-untyped-def]
        from sklearn.exceptions import ConvergenceWarning

        svm = self._svm(c, len(y))
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", ConvergenceWarning)
            svm.fit(x, y)
        return svm, not any(issubclass(w.category, ConvergenceWarning) for w in caught)

    def fit(self, X: np.ndarray, y: np.ndarray, groups: np.ndarray | None = None) -> LinearSVM:
        x = _features(X)
        self.classes_, codes = _labels(y)
        candidates = (self.C,) if isinstance(self.C, int | float) else tuple(self.C)
        score = mean_class_accuracy if self.balanced else accuracy
        if len(candidates) > 1:
            fit_i, val_i = validation_split(codes, self.validation, self.seed, groups)
            scores = []
            for c in candidates:
                scaler = _Scaler.of(x[fit_i])
                svm, _ = self._fit_one(scaler(x[fit_i]), codes[fit_i], c)
                scores.append(score(codes[val_i], svm.predict(scaler(x[val_i]))) if len(val_i) else 0.0)
            self.chosen_C = float(candidates[int(np.argmax(scores))])
        else:
            self.chosen_C = float(candidates[0])
        self.scaler_ = _Scaler.of(x)
        self.svm_, self.converged = self._fit_one(self.scaler_(x), codes, self.chosen_C)
        return self

    def decision_function(self, X: np.ndarray) -> np.ndarray:
        return self.svm_.decision_function(self.scaler_(_features(X, self.scaler_.mean.shape[0])))

    def predict(self, X: np.ndarray) -> np.ndarray:
        return self.classes_[self.svm_.predict(self.scaler_(_features(X, self.scaler_.mean.shape[0])))]


CLASSIFIERS = {"deep": DeepClassifier, "svm": LinearSVM}
"""The tables' two columns: name -> class."""


# --- scores and their bootstrap intervals (a proportion's Wilson interval: gws.app.stats.wilson) -------------------
def accuracy(y_true: np.ndarray, y_pred: np.ndarray) -> float:
    return float(np.mean(np.asarray(y_true) == np.asarray(y_pred)))


def mean_class_accuracy(y_true: np.ndarray, y_pred: np.ndarray) -> float:
    """The mean over the classes present in ``y_true`` of the fraction of each classified right (the
    paper's "average class accuracy")."""
    t, p = np.asarray(y_true), np.asarray(y_pred)
    return float(np.mean([np.mean(p[t == c] == c) for c in np.unique(t)]))


def confusion_matrix(y_true: np.ndarray, y_pred: np.ndarray, k: int) -> np.ndarray:
    """(k, k) counts: row = true class, column = predicted class (labels 0..k-1; scikit-learn's)."""
    from sklearn.metrics import confusion_matrix as counts

    return counts(np.asarray(y_true, np.int64), np.asarray(y_pred, np.int64), labels=np.arange(k)).astype(np.int64)


def bootstrap_interval(y_true: np.ndarray, y_pred: np.ndarray, score=mean_class_accuracy,  # type: ignore[no-untyped-def]
                       *, resamples: int = 1000, seed: int = 0, level: float = 0.95) -> tuple[float, float]:
    """The percentile bootstrap interval of ``score`` over the test samples (resampled with replacement,
    ``resamples`` times, drawn with ``seed``)."""
    t, p = np.asarray(y_true), np.asarray(y_pred)
    rng = np.random.default_rng(seed)
    stats = np.empty(resamples)
    for r in range(resamples):
        i = rng.integers(0, len(t), len(t))
        stats[r] = score(t[i], p[i])
    lo, hi = np.quantile(stats, [(1 - level) / 2, 1 - (1 - level) / 2])
    return float(lo), float(hi)
