"""The perception report: REPORT.md from the report :func:`gws.app.perception_eval.evaluate_perception`
returns (both tables in the paper's layout, ours beside the paper's numbers), and the PNGs beside it (the
material confusion matrices, a t-SNE or PCA of H, the auto-encoder's reconstruction of a few test
interactions), drawn with matplotlib."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from gws.app.perception_data import Part
from gws.app.perception_eval import FEATURES, WINDOW_KEYS, WINDOW_LABELS, FigureInputs, Settings
from gws.config.atomic import write_json, write_text
from gws.hal.types import MATERIAL_CLASSES

FEATURE_LABELS = {"autoencoder": "Auto-encoder (ours)", "sparse_coding": "Sparse coding (Roberge et al. 2016)",
                  "hand_crafted": "Hand crafted (Spiers et al. 2016)"}
CLASSIFIER_LABELS = {"deep": "Deep network", "svm": "SVM"}


def write_report(report: dict[str, Any], out: str | Path | None, json_path: str | Path | None = None) -> None:
    """Writes REPORT.md (``out``) and the JSON (``json_path``), each atomically; None: not that one."""
    if json_path is not None:
        write_json(json_path, report)
    if out is not None:
        write_text(out, markdown(report))


# --- REPORT.md -------------------------------------------------------------------------------------------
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


# --- figures ----------------------------------------------------------------------------------------------
def write_figures(out: Path, inputs: FigureInputs) -> dict[str, str]:
    """The PNGs in folder ``out`` (made as needed), by key: their file names (the report's ``figures``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    confusions, h, train, test, enc, settings = (inputs.confusions, inputs.h, inputs.train, inputs.test,
                                                 inputs.encoder, inputs.settings)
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
    return files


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
