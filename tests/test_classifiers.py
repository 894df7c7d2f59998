"""The two classifiers (5-layer network with cross-entropy, linear SVM with hinge loss) and the scores'
95 % intervals, on problems whose answers are known."""

from __future__ import annotations

import numpy as np
import pytest

from gws.models.classifiers import (
    DeepClassifier,
    LinearSVM,
    bootstrap_interval,
    confusion_matrix,
    mean_class_accuracy,
    validation_split,
)

SMALL = {"hidden": (32, 32, 16, 16, 8), "epochs": 60}


def _blobs(n: int, k: int, seed: int, spread: float = 0.3) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    y = np.arange(n) % k
    centres = rng.normal(0, 3, (k, 6))
    return (centres[y] + rng.normal(0, spread, (n, 6))).astype(np.float32), y


def test_the_deep_network_has_the_papers_five_layers() -> None:
    import torch.nn as nn

    net = DeepClassifier()._net(20, 7)
    widths = [m.out_features for m in net if isinstance(m, nn.Linear)]
    assert widths == [512, 512, 256, 128, 64, 7]


@pytest.mark.parametrize("k", [2, 4])
def test_the_deep_network_learns_a_separable_problem(k: int) -> None:
    x, y = _blobs(240, k, seed=k)
    labels = np.array([10, 20, 30, 40])[y]  # any label values come back as they went in
    clf = DeepClassifier(**SMALL, seed=1).fit(x[:160], labels[:160])
    assert np.mean(clf.predict(x[160:]) == labels[160:]) == 1.0
    p = clf.predict_proba(x[160:])
    assert p.shape == (80, k) and np.allclose(p.sum(axis=1), 1.0, atol=1e-5)
    # early stopping kept the best validation epoch (improvements under 1e-6 do not count)
    vals = np.array([v for _, v in clf.history])
    assert vals[clf.best_epoch] <= vals.min() + 1e-6 and (vals[:clf.best_epoch] > vals[clf.best_epoch]).all()


def test_the_deep_network_is_seeded() -> None:
    x, y = _blobs(120, 3, seed=0, spread=2.0)
    a = DeepClassifier(**SMALL, seed=5).fit(x, y).predict_proba(x)
    b = DeepClassifier(**SMALL, seed=5).fit(x, y).predict_proba(x)
    c = DeepClassifier(**SMALL, seed=6).fit(x, y).predict_proba(x)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)


def test_early_stopping_stops_on_noise() -> None:
    rng = np.random.default_rng(0)
    x, y = rng.normal(size=(200, 6)).astype(np.float32), rng.integers(0, 2, 200)
    clf = DeepClassifier(hidden=(64, 64, 32, 16, 8), epochs=300, patience=5, seed=0).fit(x, y)
    assert len(clf.history) < 300 and len(clf.history) == clf.best_epoch + 1 + 5


def test_the_svm_learns_a_separable_problem_with_the_hinge_loss() -> None:
    x, y = _blobs(240, 3, seed=7)
    svm = LinearSVM().fit(x[:160], y[:160])
    assert svm.svm_.loss == "hinge" and svm.converged
    assert np.mean(svm.predict(x[160:]) == y[160:]) == 1.0
    assert svm.chosen_C in (0.01, 0.1, 1.0)
    assert np.mean(LinearSVM(solver="sgd").fit(x[:160], y[:160]).predict(x[160:]) == y[160:]) == 1.0


def test_the_svm_minimises_the_hinge_loss_not_its_square() -> None:
    from sklearn.svm import LinearSVC

    rng = np.random.default_rng(1)
    x = rng.normal(size=(300, 4)).astype(np.float32)
    y = (x[:, 0] + 0.8 * rng.normal(size=300) > 0).astype(int)  # overlapping classes: the two losses differ
    exact = LinearSVM(C=1.0).fit(x, y)
    sgd = LinearSVM(C=1.0, solver="sgd").fit(x, y)
    xs, s = exact.scaler_(x), np.where(y == 1, 1.0, -1.0)

    def hinge_objective(w: np.ndarray, b: float) -> float:
        return float(0.5 * w @ w + np.maximum(0.0, 1.0 - s * (xs @ w + b)).sum())

    ours = hinge_objective(exact.svm_.coef_[0], float(exact.svm_.intercept_[0]))
    sq = LinearSVC(loss="squared_hinge", C=1.0, max_iter=20_000).fit(xs, y)
    assert ours < hinge_objective(sq.coef_[0], float(sq.intercept_[0])) - 1e-3
    # SGD on the same objective gets within a few per cent of liblinear's optimum
    assert ours <= hinge_objective(sgd.svm_.coef_[0], float(sgd.svm_.intercept_[0])) <= 1.03 * ours


def test_the_validation_split_keeps_groups_whole() -> None:
    y = np.repeat([0, 1, 0, 1, 0, 1, 0, 1, 0, 1], 3)
    groups = np.repeat(np.arange(10), 3)
    fit, val = validation_split(y, 0.2, seed=0, groups=groups)
    assert set(groups[fit]).isdisjoint(groups[val]) and len(fit) + len(val) == 30
    assert sorted(set(y[val])) == [0, 1]  # one group of each class


def test_mean_class_accuracy_confusion_and_the_bootstrap() -> None:
    y = np.array([0, 0, 0, 1])
    p = np.array([0, 0, 0, 0])
    assert mean_class_accuracy(y, p) == 0.5  # accuracy would say 0.75
    np.testing.assert_array_equal(confusion_matrix(y, p, 3), [[3, 0, 0], [1, 0, 0], [0, 0, 0]])
    perfect = np.arange(50) % 5
    assert bootstrap_interval(perfect, perfect, resamples=200) == (1.0, 1.0)
    rng = np.random.default_rng(0)
    t = rng.integers(0, 4, 400)
    q = np.where(rng.random(400) < 0.7, t, rng.integers(0, 4, 400))
    lo, hi = bootstrap_interval(t, q, resamples=500, seed=1)
    assert lo < mean_class_accuracy(t, q) < hi and 0.05 < hi - lo < 0.15
    assert bootstrap_interval(t, q, resamples=500, seed=1) == (lo, hi)  # seeded
    lo_s, hi_s = bootstrap_interval(t[:100], q[:100], resamples=500, seed=1)
    assert hi_s - lo_s > hi - lo  # fewer samples, wider interval


def test_mean_class_accuracy_is_scikit_learns_balanced_accuracy() -> None:
    """The same figure as ``sklearn.metrics.balanced_accuracy_score``; kept as a numpy one-liner because the
    bootstraps call it 1,000 times per cell, where scikit-learn's is slower and warns on every resample that
    predicts a class the resample lacks."""
    import warnings

    from sklearn.metrics import balanced_accuracy_score

    rng = np.random.default_rng(3)
    for _ in range(20):
        t = rng.integers(0, 7, size=int(rng.integers(5, 60)))
        p = np.where(rng.random(t.size) < 0.4, t, rng.integers(0, 7, size=t.size))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            assert mean_class_accuracy(t, p) == pytest.approx(balanced_accuracy_score(t, p), abs=1e-12)
