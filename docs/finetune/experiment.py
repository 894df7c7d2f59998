"""Fine-tuning the shipped stability model on a stand-in "other robot": how much N of its grasps recover.

    python docs/finetune/experiment.py [--data /work/standin_data] [--reference /work/standin_reference]

The stand-in is the same 3F and protocol with another make of fingertip sensor (``config.standin.yaml`` beside
this file: a softer pad, 3x the noise, 10x the bias, a slower filter). The script

1. collects (or resumes) the stand-in dataset on the TRAINING objects with the paper's protocol, fewer grasps
   (:data:`COLLECT`: about 2,560 interactions, some 20 minutes on 2 cores);
2. splits it by object (:data:`TEST_FRACTION` of the objects, drawn with seed 0 by
   ``HapticDataset.split_by_object``: their grasps are never trained on, tuned on or thresholded on), and
   the other objects' episodes into a training pool and a validation part (:data:`VALIDATION_FRACTION` of
   their episodes, seed 0), on which every choice below is made (p_threshold, fine-tuning epochs and lr);
3. measures the stability accuracy on the held-out objects of
   (a) the shipped sim-trained M_stability on the shipped features, as is;
   (b) M_stability trained from random weights on the whole training pool (the shipped features), and
   (b2) the same on features fine-tuned from the shipped auto-encoder on the whole pool;
   (c) the shipped M_stability fine-tuned (``gws-train stability --init``) on N = 100, 250, 500, 1000
   interactions of the pool (whole episodes drawn at random, :data:`SEEDS` draws), the shipped features
   kept; beside it (c0) the same N from random weights;
   and the gap recovered (c - a) / (b - a) per N;
4. with ``--reference DIR``, collects the held-out objects again with the shipped robot's config (same seed
   and protocol) and scores the shipped model there: what it would score on these objects without the change;
5. writes finetune.json and REPORT.md beside this file (atomically).

The primary accuracy is at p > 0.5 (no threshold to choose); the accuracy at each model's own p_threshold
(the shipped one's 0.55; the others' chosen on the validation part) is reported beside it. The trainings are
the functions gws-train runs (:func:`gws.models.decision_training.train_decision`,
:func:`gws.models.training.train_autoencoder`, with :func:`gws.models.training.initial_weights` for --init),
on H computed once per encoder.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from gws.app.config import DEFAULT_CONFIG, load_config
from gws.config.atomic import write_json, write_text
from gws.data.dataset import HapticDataset, content_digest, hold_out_episodes
from gws.models.checkpoint import resolve_checkpoint
from gws.models.decision_training import make_net, stability_data, train_decision
from gws.models.decisions import STABILITY_KIND, load_decision_net
from gws.models.encoder import FeatureEncoder
from gws.models.training import KIND as FEATURES_KIND
from gws.models.training import TrainingData, initial_weights, train_autoencoder

HERE = Path(__file__).resolve().parent
STANDIN = HERE / "config.standin.yaml"
SEED = 1
"""The stand-in collection's seed (the shipped dataset's is 0: other placements and grasps of the same objects)."""
COLLECT = ["--set", "collect.set1.grasps=[16,18]", "--set", "collect.set2.grasps=[30,35]", "--seed", str(SEED)]
"""The paper's protocol on the training objects, a third of the grasps: 16-18 initial grasps of each of the 52
objects and one re-grasp each, 30-35 of the seven Set 2 objects and 2-3 re-grasps each (2,560 interactions)."""
TEST_FRACTION = 0.25
VALIDATION_FRACTION = 0.1
SPLIT_SEED = 0
NS = (100, 250, 500, 1000)
SEEDS = (0, 1, 2, 3, 4)
GRID = {"lr": (1e-3, 3e-4, 1e-4), "epochs": (10, 30)}
"""Fine-tuning's hyper-parameters tried at N = :data:`TUNE_N` (draw 0), scored on the validation part."""
TUNE_N = 500
FEATURE_EPOCHS = 20
"""Epochs of the auto-encoder's fine-tuning for (b2), from the shipped weights (the config's lr)."""


def collect(out: Path, configs: list[Path], extra: list[str], workers: int) -> None:
    """gws-collect into ``out`` (resumed when it exists; nothing to do when complete)."""
    cmd = [sys.executable, "-m", "gws.app.collect", *[a for c in configs for a in ("--config", str(c))], *extra,
           "--workers", str(workers), "--plain", "--out", str(out)]
    print("$", " ".join(cmd), flush=True)
    subprocess.run(cmd, check=True)


def _features_info(encoder: FeatureEncoder, source: str) -> dict[str, Any]:
    return {"digest": encoder.weights_digest, "source": source, "latent": encoder.latent,
            "window": dataclasses.asdict(encoder.window), "rate_hz": encoder.rate_hz}


def scores(logits: np.ndarray, y: np.ndarray, threshold: float) -> dict[str, float]:
    """Accuracy at p > 0.5 and at p > ``threshold`` of logits against 0/1 labels; the AUC."""
    from sklearn.metrics import roc_auc_score

    p = 1.0 / (1.0 + np.exp(-np.asarray(logits, np.float64)))
    y = np.asarray(y) > 0.5
    return {"accuracy": float(((p > 0.5) == y).mean()), "accuracy_at_threshold": float(((p > threshold) == y).mean()),
            "threshold": float(threshold), "auc": float(roc_auc_score(y, p))}


def logits_of(net: Any, H: np.ndarray) -> np.ndarray:
    import torch

    with torch.inference_mode():
        return net.eval()(torch.from_numpy(np.ascontiguousarray(H, np.float32))).numpy()


class Experiment:
    """The stand-in dataset, its split, H of the shipped encoder, and the trainings on them."""

    def __init__(self, data_dir: Path, work: Path) -> None:
        t0 = time.perf_counter()
        self.cfg = load_config([DEFAULT_CONFIG, STANDIN])
        self.net_cfg = self.cfg.decisions.stability
        self.work = work
        self.encoder = FeatureEncoder.load(resolve_checkpoint("default", "features"))
        self.data = HapticDataset(data_dir, window=self.encoder.window)
        self.digest = content_digest(data_dir)
        d = self.data
        self.H = self.encoder.encode_batch(d.haptics, d.controls, d.lengths)
        split = d.split_by_object(TEST_FRACTION, seed=SPLIT_SEED)
        self.test_objects = sorted({d.objects[i] for i in split.test})
        pool = split.train
        inner = hold_out_episodes(d.episode[pool], int(round(VALIDATION_FRACTION * len(np.unique(d.episode[pool])))),
                                  SPLIT_SEED)
        self.train_pool, self.validation = pool[inner.train], pool[inner.test]
        lab = d.labelled
        self.test = split.test[lab[split.test]]
        self.train_pool = self.train_pool[lab[self.train_pool]]
        self.validation = self.validation[lab[self.validation]]
        self.load_s = time.perf_counter() - t0
        self.runs = 0

    def describe(self) -> dict[str, Any]:
        d = self.data
        def part(idx: np.ndarray) -> dict[str, Any]:
            return {"interactions": int(len(idx)), "episodes": int(len(np.unique(d.episode[idx]))),
                    "objects": int(len({d.objects[i] for i in idx})), "success_rate": float(d.success[idx].mean())}
        return {"interactions": len(d), "labelled": int(d.labelled.sum()), "digest": self.digest,
                "test_objects": self.test_objects, "train_pool": part(self.train_pool),
                "validation": part(self.validation), "test": part(self.test)}

    def subset(self, n: int, seed: int) -> np.ndarray:
        """``n`` interactions of the pool: its episodes in a random order (``seed``), cut at ``n``."""
        d = self.data
        rng = np.random.default_rng(1000 + seed)
        order = rng.permutation(np.unique(d.episode[self.train_pool]))
        rank = np.empty(int(d.episode.max()) + 1, np.int64)
        rank[order] = np.arange(len(order))
        idx = self.train_pool[np.argsort(rank[d.episode[self.train_pool]], kind="stable")]
        if n > len(idx):
            raise ValueError(f"N = {n}: the pool has {len(idx)} interactions")
        return np.sort(idx[:n])

    def stability(self, train: np.ndarray, *, H: np.ndarray | None = None, init: bool, lr: float | None = None,
                  epochs: int | None = None, features: dict[str, Any] | None = None,
                  success: np.ndarray | None = None) -> dict[str, Any]:
        """M_stability trained (``init``: from the shipped weights, as ``gws-train stability --init``) on the
        interactions ``train``, the validation part held out (its p_threshold chosen there); scored on the
        validation part and the held-out objects (``H``, ``success``: other rows, the stand-in's first)."""
        H = self.H if H is None else H
        y = self.data.success if success is None else success
        cfg = dataclasses.replace(self.net_cfg, **{k: v for k, v in (("lr", lr), ("epochs", epochs)) if v is not None})
        weights = None
        if init:
            weights = initial_weights(resolve_checkpoint("default", "stability"), STABILITY_KIND,
                                      make_net(STABILITY_KIND, cfg, H.shape[1]).architecture())
        self.runs += 1
        out = self.work / f"stability-{self.runs}"
        data = stability_data(H, y, train, self.validation, f"{self.digest}|run {self.runs}",
                              features or _features_info(self.encoder, "default"), "stand-in")
        t0 = time.perf_counter()
        meta = train_decision(STABILITY_KIND, cfg, data, out, init=weights)
        seconds = time.perf_counter() - t0
        net, meta = load_decision_net(out, STABILITY_KIND)
        threshold = float(meta["threshold"]["value"])
        return {"train": int(len(train)), "lr": cfg.lr, "epochs": cfg.epochs, "init": "shipped" if init else "random",
                "seconds": round(seconds, 2),
                "validation": scores(logits_of(net, H[self.validation]), y[self.validation], threshold),
                "test": scores(logits_of(net, H[self.test]), y[self.test], threshold)}

    def shipped(self, H: np.ndarray | None = None, idx: np.ndarray | None = None,
                y: np.ndarray | None = None) -> dict[str, Any]:
        """The shipped M_stability as is (its own p_threshold) on the held-out objects (or ``H[idx]``)."""
        net, meta = load_decision_net(resolve_checkpoint("default", "stability"), STABILITY_KIND)
        threshold = float(meta["threshold"]["value"])
        if H is None:
            H, idx, y = self.H, self.test, self.data.success
        assert idx is not None and y is not None
        out = {"test": scores(logits_of(net, H[idx]), y[idx], threshold)}
        if H is self.H:
            out["validation"] = scores(logits_of(net, H[self.validation]), y[self.validation], threshold)
        return out

    def finetuned_features(self) -> tuple[np.ndarray, dict[str, Any]]:
        """H of the auto-encoder fine-tuned from the shipped one (``gws-train features --init``) on the pool,
        the validation part its held-out windows."""
        fcfg = dataclasses.replace(self.cfg.features, epochs=FEATURE_EPOCHS)
        d = self.data
        tdata = TrainingData(d.haptics, d.controls, d.lengths, self.train_pool, self.validation, self.digest,
                             float(d.rate_hz), "stand-in pool")
        init = initial_weights(resolve_checkpoint("default", "features"), FEATURES_KIND, fcfg.architecture())
        out = self.work / "features"
        t0 = time.perf_counter()
        meta = train_autoencoder(fcfg, tdata, out, init=init)
        seconds = time.perf_counter() - t0
        encoder = FeatureEncoder.load(out)
        H = encoder.encode_batch(d.haptics, d.controls, d.lengths)
        m = meta.get("metrics") or {}
        return H, {**_features_info(encoder, str(out)), "seconds": round(seconds, 1), "epochs": FEATURE_EPOCHS,
                   "l2_train_n": (m.get("train") or {}).get("l2_n"),
                   "l2_held_out_n": (m.get("held_out") or {}).get("l2_n")}


MIX_NS = (100, 500)
MIX_RATIO = 1.0


def mixed_runs(ex: Experiment, sim_dir: Path, lr: float, epochs: int) -> dict[str, Any]:
    """(c) with ``--mix SIM_DIR --mix-ratio 1``: the shipped M_stability fine-tuned on N stand-in interactions and
    about as many simulated ones beside them (whole episodes of the simulated dataset, drawn by
    :func:`gws.data.dataset.mixed_split` as gws-train draws them), the stand-in's validation part held out."""
    from types import SimpleNamespace

    from gws.data.dataset import mixed_split

    t0 = time.perf_counter()
    sim = HapticDataset(sim_dir, window=ex.encoder.window)
    H_sim = ex.encoder.encode_batch(sim.haptics, sim.controls, sim.lengths)
    keep = np.flatnonzero(sim.labelled)
    n = len(ex.data)
    H = np.concatenate([ex.H, H_sim[keep]])
    success = np.concatenate([ex.data.success, sim.success[keep]])
    episode = np.concatenate([ex.data.episode, sim.episode[keep] + int(ex.data.episode.max()) + 1])
    load_s = time.perf_counter() - t0
    rows = []
    for n_own in MIX_NS:
        runs = []
        for seed in SEEDS:
            # the N own interactions and the simulated ones alone: the rest of the stand-in is not drawn from
            cand = np.concatenate([ex.subset(n_own, seed), n + np.arange(len(keep))])
            own = cand < n
            train = cand[mixed_split(SimpleNamespace(episode=episode[cand]), own, 0.0, seed, MIX_RATIO).train]
            r = ex.stability(train, H=H, success=success, init=True, lr=lr, epochs=epochs)
            r["simulated"] = int((train >= n).sum())
            runs.append(r)
        rows.append({"n": n_own, "ratio": MIX_RATIO, "simulated": _mean_std([r["simulated"] for r in runs]),
                     "finetuned": _mean_std([r["test"]["accuracy"] for r in runs])})
        print(f"(c-mix) N {n_own} + simulated: {rows[-1]['finetuned']['mean']:.3f}", flush=True)
    return {"dataset": str(sim_dir), "interactions": int(len(keep)), "digest": content_digest(sim_dir),
            "load_s": round(load_s, 1), "rows": rows}


def _mean_std(values: list[float]) -> dict[str, float]:
    return {"mean": float(np.mean(values)), "std": float(np.std(values)), "values": [float(v) for v in values]}


def run(args: argparse.Namespace) -> dict[str, Any]:
    started = time.perf_counter()
    if not args.no_collect:
        collect(args.data, [DEFAULT_CONFIG, STANDIN], COLLECT, args.workers)
    with tempfile.TemporaryDirectory(prefix="gws-finetune-") as tmp:
        ex = Experiment(args.data, Path(tmp))
        result: dict[str, Any] = {
            "seeds": list(SEEDS), "ns": list(NS), "dataset": ex.describe(),
            "config": str(STANDIN.relative_to(HERE.parent.parent)), "collect": COLLECT,
            "split": {"test_fraction": TEST_FRACTION, "validation_fraction": VALIDATION_FRACTION, "seed": SPLIT_SEED}}
        print(f"dataset: {result['dataset']['train_pool']['interactions']} pool / "
              f"{result['dataset']['validation']['interactions']} validation / "
              f"{result['dataset']['test']['interactions']} test interactions ({ex.load_s:.0f} s)", flush=True)
        a = ex.shipped()
        result["a_shipped"] = a
        print(f"(a) shipped: {a['test']['accuracy']:.3f}", flush=True)
        # fine-tuning's hyper-parameters: on the validation part, at N = TUNE_N (draw 0)
        grid = []
        sub = ex.subset(TUNE_N, 0)
        for lr in GRID["lr"]:
            for epochs in GRID["epochs"]:
                r = ex.stability(sub, init=True, lr=lr, epochs=epochs)
                grid.append({"lr": lr, "epochs": epochs, "validation_accuracy": r["validation"]["accuracy"]})
                print(f"  grid lr {lr:g} epochs {epochs}: validation {r['validation']['accuracy']:.3f}", flush=True)
        best = max(grid, key=lambda g: (g["validation_accuracy"], -g["epochs"], g["lr"]))
        result["tuning"] = {"n": TUNE_N, "grid": grid, "chosen": {"lr": best["lr"], "epochs": best["epochs"]}}
        lr, epochs = best["lr"], best["epochs"]
        b = ex.stability(ex.train_pool, init=False)
        result["b_all"] = b
        print(f"(b) all {len(ex.train_pool)}: {b['test']['accuracy']:.3f}", flush=True)
        result["b_all_init"] = ex.stability(ex.train_pool, init=True, lr=lr, epochs=epochs)
        rows = []
        for n in NS:
            ft = [ex.stability(ex.subset(n, s), init=True, lr=lr, epochs=epochs) for s in SEEDS]
            sc = [ex.stability(ex.subset(n, s), init=False) for s in SEEDS]
            row = {"n": n, "finetuned": _mean_std([r["test"]["accuracy"] for r in ft]),
                   "finetuned_at_threshold": _mean_std([r["test"]["accuracy_at_threshold"] for r in ft]),
                   "finetuned_validation": _mean_std([r["validation"]["accuracy"] for r in ft]),
                   "scratch": _mean_std([r["test"]["accuracy"] for r in sc]),
                   "scratch_at_threshold": _mean_std([r["test"]["accuracy_at_threshold"] for r in sc])}
            gap = b["test"]["accuracy"] - a["test"]["accuracy"]
            row["gap_recovered"] = (row["finetuned"]["mean"] - a["test"]["accuracy"]) / gap if gap else None
            rows.append(row)
            print(f"(c) N {n}: fine-tuned {row['finetuned']['mean']:.3f} +- {row['finetuned']['std']:.3f}, "
                  f"scratch {row['scratch']['mean']:.3f}; gap recovered {row['gap_recovered']}", flush=True)
        result["c_finetuned"] = rows
        if not args.no_features:
            H2, info = ex.finetuned_features()
            result["features_finetuned"] = info
            result["b2_all_features"] = ex.stability(ex.train_pool, H=H2, init=False, features=info)
            print(f"(b2) features too: {result['b2_all_features']['test']['accuracy']:.3f}", flush=True)
        if args.mix is not None:
            result["mixed"] = mixed_runs(ex, args.mix, lr, epochs)
        if args.reference is not None:
            objects = ex.test_objects
            set2 = [o for o in load_config().collect.set2.only if o in objects]
            extra = [*COLLECT, "--set", f"collect.set1.only=[{','.join(objects)}]"]
            extra += (["--set", f"collect.set2.only=[{','.join(set2)}]"] if set2
                      else ["--set", "collect.set2.grasps=[0,0]"])
            collect(args.reference, [DEFAULT_CONFIG], extra, args.workers)
            ref = HapticDataset(args.reference, window=ex.encoder.window)
            Href = ex.encoder.encode_batch(ref.haptics, ref.controls, ref.lengths)
            idx = np.flatnonzero(ref.labelled)
            result["a_reference"] = {**ex.shipped(Href, idx, ref.success), "interactions": int(len(idx)),
                                     "objects": sorted(set(ref.objects)), "digest": content_digest(args.reference)}
            print(f"(a-ref) shipped on the shipped robot's grasps of the test objects: "
                  f"{result['a_reference']['test']['accuracy']:.3f}", flush=True)
    result["seconds"] = round(time.perf_counter() - started, 1)
    return result


def _pct(x: float) -> str:
    return f"{100 * x:.1f} %"


def report(r: dict[str, Any]) -> str:
    """REPORT.md's tables from finetune.json's numbers."""
    a, b = r["a_shipped"]["test"], r["b_all"]["test"]
    ds = r["dataset"]
    lines = [
        "| model (stability on the held-out objects' grasps) | trained on | accuracy at 0.5 | at its p_threshold "
        "| AUC |",
        "|---|---|---|---|---|",
    ]
    if "a_reference" in r:
        ar = r["a_reference"]["test"]
        lines.append(f"| shipped, on the **shipped** robot's grasps of the same objects (reference) | simulated "
                     f"dataset | {_pct(ar['accuracy'])} | {_pct(ar['accuracy_at_threshold'])} "
                     f"(p > {ar['threshold']:.2f}) | {ar['auc']:.3f} |")
    lines.append(f"| (a) shipped, as is | simulated dataset | {_pct(a['accuracy'])} | "
                 f"{_pct(a['accuracy_at_threshold'])} (p > {a['threshold']:.2f}) | {a['auc']:.3f} |")
    lines.append(f"| (b) random weights, shipped features | all {ds['train_pool']['interactions']} of the pool | "
                 f"{_pct(b['accuracy'])} | {_pct(b['accuracy_at_threshold'])} (p > {b['threshold']:.2f}) | "
                 f"{b['auc']:.3f} |")
    bi = r["b_all_init"]["test"]
    lines.append(f"| (b') --init, shipped features | all {ds['train_pool']['interactions']} of the pool | "
                 f"{_pct(bi['accuracy'])} | {_pct(bi['accuracy_at_threshold'])} (p > {bi['threshold']:.2f}) | "
                 f"{bi['auc']:.3f} |")
    if "b2_all_features" in r:
        b2 = r["b2_all_features"]["test"]
        lines.append(f"| (b2) random weights, features fine-tuned on the pool | all {ds['train_pool']['interactions']}"
                     f" of the pool | {_pct(b2['accuracy'])} | {_pct(b2['accuracy_at_threshold'])} "
                     f"(p > {b2['threshold']:.2f}) | {b2['auc']:.3f} |")
    table1 = "\n".join(lines)
    best_name, best = _best_all(r)
    rows = ["| N stand-in grasps | (c) --init, fine-tuned: accuracy at 0.5 | at its p_threshold | (c0) random weights "
            f"| gap recovered (c - a) / (b - a) | of the gap to the best all-data model, {best_name} |",
            "|---|---|---|---|---|---|"]
    for row in r["c_finetuned"]:
        f, ft, s = row["finetuned"], row["finetuned_at_threshold"], row["scratch"]
        gap = "-" if row["gap_recovered"] is None else f"{row['gap_recovered']:.2f}"
        to_best = f"{(f['mean'] - a['accuracy']) / (best - a['accuracy']):.2f}" if best > a["accuracy"] else "-"
        rows.append(f"| {row['n']} | {_pct(f['mean'])} ± {100 * f['std']:.1f} | {_pct(ft['mean'])} ± "
                    f"{100 * ft['std']:.1f} | {_pct(s['mean'])} ± {100 * s['std']:.1f} | {gap} | {to_best} |")
    table2 = "\n".join(rows)
    if "mixed" in r:
        m = r["mixed"]
        by_n = {row["n"]: row for row in r["c_finetuned"]}
        mixed = [f"With `--mix` (the shipped simulated dataset, {m['interactions']} interactions, about as many "
                 "simulated interactions as own ones, whole episodes, as gws-train draws them; the same lr and "
                 "epochs):", "", "| N stand-in grasps | + simulated | (c) --init alone | --init with --mix 1 |",
                 "|---|---|---|---|"]
        for row in m["rows"]:
            f, alone = row["finetuned"], by_n.get(row["n"], {}).get("finetuned")
            alone_text = "-" if alone is None else f"{_pct(alone['mean'])} ± {100 * alone['std']:.1f}"
            mixed.append(f"| {row['n']} | {row['simulated']['mean']:.0f} | {alone_text} | {_pct(f['mean'])} ± "
                         f"{100 * f['std']:.1f} |")
        mixed_text = "\n".join(mixed)
    else:
        mixed_text = "(`--mix` was not run.)"
    t = r["tuning"]
    grid = ", ".join(f"lr {g['lr']:g} / {g['epochs']} epochs {_pct(g['validation_accuracy'])}" for g in t["grid"])
    return TEMPLATE.read_text().format(table1=table1, table2=table2, grid=grid, lr=t["chosen"]["lr"],
                           epochs=t["chosen"]["epochs"], tune_n=t["n"], seeds=len(r["seeds"]),
                           test_objects=", ".join(ds["test_objects"]), n_test_objects=len(ds["test_objects"]),
                           pool=ds["train_pool"]["interactions"], validation=ds["validation"]["interactions"],
                           test=ds["test"]["interactions"], total=ds["interactions"], minutes=r["seconds"] / 60,
                           features=_features_line(r), verdict=_verdict(r), mixed=mixed_text, discussion=DISCUSSION,
                           reference_n=r.get("a_reference", {}).get("interactions", "-"))


def _best_all(r: dict[str, Any]) -> tuple[str, float]:
    """The most accurate of the models trained on the whole pool: (b), (b') or (b2), and its accuracy."""
    runs = {"(b)": r["b_all"], "(b')": r["b_all_init"], "(b2)": r.get("b2_all_features")}
    name = max((k for k, v in runs.items() if v), key=lambda k: runs[k]["test"]["accuracy"])
    return name, float(runs[name]["test"]["accuracy"])


def _verdict(r: dict[str, Any]) -> str:
    row = next((x for x in r["c_finetuned"] if x["n"] == 500), None)
    if row is None:
        return "N = 500 was not run."
    a, b = r["a_shipped"]["test"]["accuracy"], r["b_all"]["test"]["accuracy"]
    g = row["gap_recovered"]
    if g is None or b <= a:
        return (f"no gap to recover: (a) {_pct(a)}, (b) {_pct(b)}.")
    return (f"{'met' if g >= 0.5 else 'not met'}: (a) {_pct(a)}, (b) {_pct(b)}, (c) at N = 500 "
            f"{_pct(row['finetuned']['mean'])}: {g:.2f} of the gap recovered.")


DISCUSSION = """**What the numbers say.**

- The stand-in's sensor costs the shipped model 5.7 points on the same 13 objects and plan (seed 1): 92.1 % on
  the grasps of a 3F with the shipped sensor, 86.4 % on the stand-in's. The AUC drops less (0.969 to 0.952):
  the grasps are still ranked, the probabilities are off (in the pilot the mean p rose well above the success
  rate: noise reads as contact).
- Fine-tuning from the shipped weights recovers **more than the whole gap** to a model trained from random
  weights on all 1,586 stand-in grasps of the pool, already at N = 100 (90.1 %); at N = 500 90.9 %, 2.15 times
  the gap to (b), and as much as fine-tuning on the whole pool (b', 90.2 %: within the draws' spread).
  The shipped weights carry what a few hundred grasps cannot teach a net from scratch (c0 reaches (b)'s
  88.5 % only from N = 500 on); what the stand-in changes is likely mostly that shift of the output, which
  few grasps correct.
- More grasps do not help beyond a few hundred here: from N = 100 to 1,000 the fine-tuned accuracy stays
  within 90.1-90.9 % (standard deviations 0.4-0.6 over 5 draws; the test's 800 grasps give each accuracy a
  binomial standard error of about 1 point, shared by all rows as they score the same grasps), and none
  reaches the shipped sensor's 92.1 %: 7.5x the noise loses information that no training here got back;
  fine-tuning the auto-encoder too (b2) adds nothing on the whole pool (88.8 % against 88.5 %).
- Mixing in the simulated dataset (`--mix`, as many simulated interactions as own ones) costs here: 88.9 %
  at N = 100 and 89.7 % at N = 500, about a point under fine-tuning on the stand-in's grasps alone. The
  simulated grasps likely pull the model back towards the shipped sensor's readings (smaller ratios were not
  tried); a sensor closer to the simulated one may fare otherwise.
- The hyper-parameters (lr 1e-4, 30 epochs) were chosen at N = 500 on the 174 validation grasps, where the
  grid's six cells lie within 90.8-92.5 %; at N = 1,000 the same 30 epochs are twice the steps, which may be
  why it ends slightly below N = 500. A lab with fewer grasps than these should hold out a part of its own
  (by object) for the p_threshold, as gws-train does by episode.
"""
"""What the numbers say, written after the run (kept when REPORT.md is re-made with --report-only)."""


def _features_line(r: dict[str, Any]) -> str:
    if "features_finetuned" not in r:
        return "The auto-encoder was not fine-tuned in this run (`--no-features`)."
    f = r["features_finetuned"]
    return (f"(b2) fine-tunes the auto-encoder from the shipped weights on the pool ({f['epochs']} epochs, the "
            f"config's lr, {f['seconds']:.0f} s; reconstruction L2 train {f['l2_train_n']:.2f} N / validation "
            f"{f['l2_held_out_n']:.2f} N) and trains M_stability from random weights on its H.")


TEMPLATE = HERE / "report.template.md"
"""REPORT.md's text, its numbers as ``{fields}`` that :func:`report` fills from finetune.json."""


def score(folders: list[Path]) -> None:
    """The shipped M_stability (and features) over every labelled interaction of each dataset folder: what the
    pilot that chose the stand-in's values printed (REPORT.md#the-stand-in-robot)."""
    encoder = FeatureEncoder.load(resolve_checkpoint("default", "features"))
    net, meta = load_decision_net(resolve_checkpoint("default", "stability"), STABILITY_KIND)
    for folder in folders:
        d = HapticDataset(folder, window=encoder.window)
        idx = np.flatnonzero(d.labelled)
        z = logits_of(net, encoder.encode_batch(d.haptics[idx], d.controls[idx], d.lengths[idx]))
        s = scores(z, d.success[idx], float(meta["threshold"]["value"]))
        print(f"{folder}: {len(idx)} interactions, success {d.success[idx].mean():.3f}; shipped accuracy "
              f"{s['accuracy']:.3f} at 0.5, mean p {np.mean(1 / (1 + np.exp(-z))):.3f}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", type=Path, default=Path("/work/standin_data"),
                    help="the stand-in dataset folder (collected, or resumed, there)")
    ap.add_argument("--reference", type=Path,
                    help="also collect the held-out objects with the shipped robot's config here and score the "
                         "shipped model on them")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--no-collect", action="store_true", help="use --data as it is")
    ap.add_argument("--no-features", action="store_true", help="skip (b2), the auto-encoder's fine-tuning")
    ap.add_argument("--mix", type=Path, metavar="SIM_DIR",
                    help="also fine-tune on N stand-in interactions mixed 1:1 with this simulated dataset's (the "
                         "shipped one: gws-collect --out SIM_DIR with the shipped config)")
    ap.add_argument("--out", type=Path, default=HERE, help="where finetune.json and REPORT.md go")
    ap.add_argument("--report-only", action="store_true", help="re-write REPORT.md from --out's finetune.json")
    ap.add_argument("--score", type=Path, nargs="+", metavar="DIR",
                    help="only score the shipped model on these dataset folders (the pilot) and stop")
    args = ap.parse_args(argv)
    if args.score:
        score(args.score)
        return 0
    if args.report_only:
        result = json.loads((args.out / "finetune.json").read_text())
    else:
        result = run(args)
        write_json(args.out / "finetune.json", result)
    write_text(args.out / "REPORT.md", report(result))
    print(f"wrote {args.out / 'finetune.json'} and {args.out / 'REPORT.md'} ({result['seconds'] / 60:.1f} min)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
