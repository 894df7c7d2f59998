"""PNG plots for users: the belief over the box after each scan, with probe paths and the truth."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Rectangle  # noqa: E402


def _save(fig: Any, path: str | Path, title: str, dpi: int) -> Path:
    """Title, layout, write the PNG (its folder made as needed), close the figure."""
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def plot_beliefs(path: str | Path, probes: Sequence[Mapping[str, Any]], beliefs: Sequence[Any],
                 box_center: Sequence[float], box_size: Sequence[float],
                 true_xy: Sequence[float] | None = None, title: str = "",
                 start_xy: Sequence[float] | None = None) -> Path:
    """One panel per scan: the particles after it, every probe path so far (the current one bold; a red
    cross where it touched, labelled with the finger that felt it), the estimate and its spread, the true
    object position (a star) and, with ``start_xy``, where the object stood before the scans (hollow)."""
    n = len(beliefs)
    if n == 0:
        raise ValueError("no beliefs to plot: the episode made no scans")
    cols = min(4, n)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 2.8 * rows), squeeze=False)
    cx, cy = box_center
    sx, sy = box_size
    for k, ax in enumerate(axes.flat):
        if k >= n:
            ax.axis("off")
            continue
        b = beliefs[k]
        pts = np.asarray(b.particles)
        ax.scatter(pts[:, 0], pts[:, 1], s=1, alpha=0.25, color="tab:blue", rasterized=True)
        ax.add_patch(Rectangle((cx - sx / 2, cy - sy / 2), sx, sy, fill=False, color="k", lw=1))
        for j, p in enumerate(probes[: k + 1]):
            end = p["contact"] if p["contact"] is not None else p["end"]
            ax.plot([p["start"][0], end[0]], [p["start"][1], end[1]], color="tab:orange",
                    lw=2.0 if j == k else 0.8, alpha=1.0 if j == k else 0.5)
            if p["contact"] is not None:
                ax.plot(*p["contact"], "x", color="tab:red", ms=7 if j == k else 4, mew=2)
                if p.get("finger"):
                    ax.annotate(p["finger"], p["contact"], fontsize=5, color="tab:red",
                                xytext=(2, 2), textcoords="offset points")
        ex, ey = b.estimate
        ax.add_patch(plt.Circle((ex, ey), b.spread, fill=False, color="tab:green", lw=1.2))
        ax.plot(ex, ey, "+", color="tab:green", ms=9, mew=2)
        if start_xy is not None:
            ax.plot(start_xy[0], start_xy[1], "*", color="none", mec="k", ms=10)
        if true_xy is not None:
            ax.plot(true_xy[0], true_xy[1], "*", color="gold", mec="k", ms=12)
        hit = "contact" if probes[k]["contact"] is not None else "free"
        ax.set_title(f"scan {k + 1} ({hit}), spread {100 * b.spread:.1f} cm", fontsize=8)
        ax.set_aspect("equal")
        ax.set_xlim(cx - sx / 2 - 0.02, cx + sx / 2 + 0.02)
        ax.set_ylim(cy - sy / 2 - 0.02, cy + sy / 2 + 0.02)
        ax.tick_params(labelsize=6)
    return _save(fig, path, title, dpi=110)


FINGERS = ("A", "B", "C")
FRAME_EVENTS = ("scene", "before", "during", "after")
EVENT_MARKS = ("close", "lift", "hold", "end")


def plot_interactions(path: str | Path, interactions: Sequence[Mapping[str, Any]], title: str = "") -> Path:
    """One column per interaction: the force magnitude of each finger over time with the events marked
    (as the paper's Figure 5), and below it the RGB frames at the four events where recorded."""
    n = len(interactions)
    if n == 0:
        raise ValueError("no interactions to plot")
    has_frames = any(it.get("frames") for it in interactions)
    rows = 2 if has_frames else 1
    fig = plt.figure(figsize=(4.8 * n, 3.0 + (1.3 if has_frames else 0)))
    grid = fig.add_gridspec(rows, n, height_ratios=[2.4, 1.0][:rows])
    for j, it in enumerate(interactions):
        ax = fig.add_subplot(grid[0, j])
        t, hap = np.asarray(it["t"]), np.asarray(it["haptics"])
        for i, name in enumerate(FINGERS):
            ax.plot(t, hap[:, 4 * i], lw=1.0, label=f"finger {name}")
        for ev in EVENT_MARKS:
            if ev in it["events"]:
                ax.axvline(it["events"][ev], color="k", lw=0.6, ls="--")
                ax.text(it["events"][ev], ax.get_ylim()[1], ev, fontsize=7, rotation=90, va="top", ha="right")
        label = "success" if it["success"] else "failure"
        ax.set_title(f"{it['kind']} {j}: {it['mode']}, {label}", fontsize=9)
        ax.set_xlabel("time since approach (s)")
        if j == 0:
            ax.set_ylabel("force magnitude (N)")
            ax.legend(fontsize=7, loc="upper left")
        if not has_frames:
            continue
        cells = grid[1, j].subgridspec(1, len(FRAME_EVENTS), wspace=0.05)
        for r, ev in enumerate(FRAME_EVENTS):
            fa = fig.add_subplot(cells[0, r])
            fa.axis("off")
            img = it.get("frames", {}).get(ev, {}).get("rgb")
            if img is not None:
                fa.imshow(img)
            fa.set_title(ev, fontsize=8)
    return _save(fig, path, title, dpi=90)
