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


def plot_episode_overview(path: str | Path, episode: Mapping[str, Any], box_center: Sequence[float],
                          box_size: Sequence[float], title: str = "") -> Path:
    """One recorded episode (a :func:`gws.data.records.read_episodes` dict) in one picture: the belief after
    the last scan with every probe line (a red cross where a sensor felt the object, the finger beside it),
    the estimate and its spread, the object's true position (a star; the simulator's, recorded for
    evaluation) and each grasp's palm position; beside it, per grasp, the three fingertip force magnitudes
    over time with the close and lift marked, and the decision taken."""
    beliefs, probes, its = episode["beliefs"], episode["probes"], episode["interactions"]
    if "particles" not in beliefs or not len(beliefs["particles"]):
        raise ValueError(f"episode {episode.get('id', '?')}: no belief recorded (a run without scans)")
    n = max(1, len(its))
    fig = plt.figure(figsize=(3.6 + 3.0 * n, 3.4))
    grid = fig.add_gridspec(1, n + 1, width_ratios=[1.25] + [1.0] * n)
    ax = fig.add_subplot(grid[0, 0])
    cx, cy = box_center
    sx, sy = box_size
    pts = np.asarray(beliefs["particles"][-1])
    ax.scatter(pts[:, 0], pts[:, 1], s=1, alpha=0.25, color="tab:blue", rasterized=True, label="particles")
    ax.add_patch(Rectangle((cx - sx / 2, cy - sy / 2), sx, sy, fill=False, color="k", lw=1))
    for k in range(len(probes["start"])):
        contact = probes["contact"][k]
        touched = bool(np.all(np.isfinite(contact)))
        end = contact if touched else probes["end"][k]
        ax.plot([probes["start"][k][0], end[0]], [probes["start"][k][1], end[1]], color="tab:orange", lw=0.9)
        if touched:
            ax.plot(*contact, "x", color="tab:red", ms=5, mew=1.8)
            finger = probes["finger"][k].decode() if isinstance(probes["finger"][k], bytes) else probes["finger"][k]
            if finger:
                ax.annotate(finger, contact, fontsize=6, color="tab:red", xytext=(2, 2), textcoords="offset points")
    ex, ey = beliefs["estimate"][-1]
    ax.add_patch(plt.Circle((ex, ey), float(beliefs["spread"][-1]), fill=False, color="tab:green", lw=1.2))
    ax.plot(ex, ey, "+", color="tab:green", ms=9, mew=2, label="estimate")
    for j, it in enumerate(its):
        ax.plot(it["pose"][0], it["pose"][1], "o", mfc="none", color="tab:purple", ms=6, mew=1.5)
        ax.annotate(str(j + 1), it["pose"][:2], fontsize=6, color="tab:purple", xytext=(3, -7),
                    textcoords="offset points")
    true = episode.get("true_pose")
    if true is not None and np.all(np.isfinite(np.asarray(true)[:2])):
        ax.plot(true[0], true[1], "*", color="gold", mec="k", ms=12, label="object (truth)")
    ax.set_title(f"{len(probes['start'])} scans, spread {100 * float(beliefs['spread'][-1]):.1f} cm; "
                 f"grasps 1-{len(its)}", fontsize=8)
    ax.set_aspect("equal")
    ax.set_xlim(cx - sx / 2 - 0.02, cx + sx / 2 + 0.02)
    ax.set_ylim(cy - sy / 2 - 0.02, cy + sy / 2 + 0.02)
    ax.tick_params(labelsize=6)
    ax.legend(fontsize=6, loc="lower left", markerscale=0.8)
    for j, it in enumerate(its):
        fa = fig.add_subplot(grid[0, j + 1])
        t, hap = np.asarray(it["t"]), np.asarray(it["haptics"])
        for i, name in enumerate(FINGERS):
            fa.plot(t, hap[:, 4 * i], lw=1.0, label=f"finger {name}")
        for ev in ("close", "lift"):
            if ev in it["events"]:
                fa.axvline(it["events"][ev], color="k", lw=0.6, ls="--")
                fa.text(it["events"][ev], 0.98, ev, fontsize=6, rotation=90, va="top", ha="right",
                        transform=fa.get_xaxis_transform())
        p = it.get("p_stable")
        p_text = "" if p is None or not np.isfinite(p) else f", p = {p:.2f}"
        fa.set_title(f"grasp {j + 1} ({it['kind']}, {it['mode']}{p_text}): "
                     f"{'held' if it['success'] else 'not held'}", fontsize=8)
        fa.set_xlabel("s since the approach", fontsize=7)
        fa.tick_params(labelsize=6)
        if j == 0:
            fa.set_ylabel("fingertip force (N)", fontsize=7)
            fa.legend(fontsize=6, loc="upper left")
    return _save(fig, path, title, dpi=110)
