"""How much of an interaction's material the signals hold at all: a strong off-the-shelf classifier on raw samples.

    python docs/perception/ceiling.py DATA_DIR [--length 4.0] [--out docs/perception/ceiling.json]

Not one of the paper's features: a check of the perception table's material rows. Per interaction, the 12
haptic channels and the 4 control channels sampled at 40 instants from 0.1 s to ``--length`` s after the
approach (linear interpolation), with each channel's maximum and spread over the window: 672 numbers.
scikit-learn's HistGradientBoostingClassifier (300 rounds, its defaults otherwise) is scored by mean class
accuracy (balanced accuracy) on the paper's split (80 % of the interactions to train on, stratified by
material, seed 0) and with objects held out (5 folds of objects, scikit-learn's GroupKFold, the predictions
pooled), over all interactions and over those whose fingers touched the object before the lift (the
simulator's ``truth_touched_before_lift``; the rest carry nothing of the object). If this classifier,
given every sample, stays near chance with objects held out, no feature of the same signals does better
by much: the information is not in them. About 13 min on 2 cores for the 7,554 interactions of the
default dataset.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import h5py
import numpy as np
from sklearn.ensemble import HistGradientBoostingClassifier
from sklearn.metrics import balanced_accuracy_score, confusion_matrix
from sklearn.model_selection import GroupKFold, train_test_split

from gws.config.atomic import write_json


def load(folder: Path, length: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, list[str]]:
    """(features, material index, object name, touched before the lift, material names) of every interaction."""
    rows, labels, objects, touched, names = [], [], [], [], {}
    for f in sorted(folder.glob("*.h5")):
        with h5py.File(f, "r") as h:
            for eid in h["episodes"]:
                g = h["episodes"][eid]
                material, name = str(g.attrs["object_material"]), str(g.attrs["object_name"])
                for j in g["interactions"]:
                    ig = g["interactions"][j]
                    t = ig["t"][()]
                    if t.size == 0:
                        continue
                    t0 = json.loads(ig.attrs["events"])["approach"]
                    signals = np.concatenate([ig["haptics"][()], ig["controls"][()]], axis=1)
                    grid = t0 + np.linspace(0.1, length, 40)
                    samples = np.stack([np.interp(grid, t, signals[:, k]) for k in range(signals.shape[1])], 1)
                    window = (t >= t0) & (t < t0 + length)
                    rows.append(np.concatenate([samples.ravel(), signals[window].max(0), signals[window].std(0)]))
                    labels.append(names.setdefault(material, len(names)))
                    objects.append(name)
                    touched.append(bool(ig.attrs.get("truth_touched_before_lift", 1.0)))
    if not rows:
        raise SystemExit(f"ceiling.py: {folder} holds no interactions (expected a gws-collect folder of *.h5)")
    return (np.array(rows), np.array(labels), np.array(objects), np.array(touched),
            sorted(names, key=names.get))


def _classifier() -> HistGradientBoostingClassifier:
    return HistGradientBoostingClassifier(max_iter=300, learning_rate=0.1, random_state=0)


def _scores(y: np.ndarray, pred: np.ndarray, touched: np.ndarray) -> dict[str, object]:
    return {"mean_class_accuracy": round(100 * balanced_accuracy_score(y, pred), 1),
            "touched_only": round(100 * balanced_accuracy_score(y[touched], pred[touched]), 1),
            "n": int(len(y)), "confusion": confusion_matrix(y, pred).tolist()}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("data", type=Path)
    ap.add_argument("--length", type=float, default=4.0, help="s after the approach (4.0: the paper's window)")
    ap.add_argument("--out", type=Path, help="the figures as JSON")
    args = ap.parse_args(argv)
    x, y, objects, touched, names = load(args.data, args.length)
    train, test = train_test_split(np.arange(len(y)), test_size=0.2, random_state=0, stratify=y)
    split = _scores(y[test], _classifier().fit(x[train], y[train]).predict(x[test]), touched[test])
    pred = np.zeros_like(y)
    for a, b in GroupKFold(5).split(x, y, objects):
        pred[b] = _classifier().fit(x[a], y[a]).predict(x[b])
    held = _scores(y, pred, touched)
    result = {"data": str(args.data), "length_s": args.length, "features": int(x.shape[1]), "materials": names,
              "touched_share": round(float(touched.mean()), 3), "split_80_20": split, "objects_held_out": held}
    print(json.dumps(result, indent=1))
    if args.out:
        write_json(args.out, result)
    return 0


if __name__ == "__main__":
    sys.exit(main())
