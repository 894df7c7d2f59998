"""``gws-train``: trains the learned models from a collected dataset.

``gws-train features --data DIR --out CKPT_DIR`` trains the conditional auto-encoder (the ``features:``
section of the config) on every interaction of DIR, the episodes split by ``features.held_out`` for the
held-out reconstruction error. After every epoch CKPT_DIR holds a checkpoint (``weights.safetensors``,
``meta.json``) and ``training_curve.png``; the same command started again continues from the last epoch,
and a CKPT_DIR holding another configuration's or dataset's checkpoint is refused. The training is seeded
and deterministic on the CPU (:mod:`gws.models.training`).

Exit status: 0 done, 2 bad input (configuration, dataset, checkpoint folder; nothing is written), 130
interrupted (the last epoch's checkpoint is kept).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.progress import BarColumn, Progress, TaskID, TextColumn, TimeElapsedColumn, TimeRemainingColumn

from gws.app.config import ConfigError, add_config_argument, build_dataclass, load_config
from gws.config.atomic import replacing
from gws.data.dataset import HapticDataset, content_digest
from gws.data.records import RecordError

CURVE = "training_curve.png"
OWN_FILES = ("weights.safetensors", "meta.json", CURVE)
"""What gws-train writes into a checkpoint folder; a folder holding anything else is not one of ours."""
PLOT_EVERY_S = 30.0
"""The training curve is redrawn after an epoch at most this often (a plot costs about a second), and
after the last."""
PAPER_L2 = (0.81, 1.1)
"""The paper's reconstruction error (L2, N): train, held-out (SPEC section 2)."""


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog="gws-train", description=__doc__.split("\n\n")[0].replace("``", ""))
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")
    f = sub.add_parser("features", help="the conditional LSTM auto-encoder (haptic features H)",
                       description="Trains the conditional auto-encoder of the features: section; resumable.")
    f.add_argument("--data", required=True, type=Path, help="a dataset folder (gws-collect --out) or record file")
    f.add_argument("--out", required=True, type=Path, help="the checkpoint folder (created; an existing one "
                                                             "of the same run is continued)")
    add_config_argument(f)
    f.add_argument("--epochs", type=int, help="features.epochs")
    f.add_argument("--seed", type=int, help="features.seed (initial weights, batch order, held-out split)")
    f.add_argument("--held-out", type=float, help="features.held_out: the fraction of episodes held out")
    f.add_argument("--threads", type=int, help="features.threads: torch CPU threads")
    f.add_argument("--plain", action="store_true", help="plain lines, no progress bar (also off a terminal)")
    return ap.parse_args(argv)


def _features(args: argparse.Namespace) -> Any:
    """The features: section with the command line's overrides, each checked like a config value."""
    cfg = load_config(args.config)
    overrides = {k: v for k, v in (("epochs", args.epochs), ("seed", args.seed), ("held_out", args.held_out),
                                   ("threads", args.threads)) if v is not None}
    for key, value in overrides.items():
        build_dataclass(type(cfg.features), {key: value}, "features", f"--{key.replace('_', '-')}")
    return dataclasses.replace(cfg.features, **overrides)


def _check_out(out: Path) -> None:
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out}: is a file: expected a checkpoint folder (new, or one gws-train wrote)")
    if out.is_dir():
        foreign = sorted(p.name for p in out.iterdir() if p.name not in OWN_FILES and not p.name.startswith("."))
        if foreign and not (out / "meta.json").exists():
            raise ValueError(f"--out {out}: holds {', '.join(foreign[:3])}{' ...' if len(foreign) > 3 else ''} "
                             "and no checkpoint: expected a new or empty folder, or one gws-train wrote")


def plot_curve(path: Path, history: list[dict[str, Any]], title: str) -> None:
    """Training and held-out reconstruction error per epoch (RMS and per-step L2, N) as a PNG, atomically."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    epochs = [h["epoch"] for h in history]
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for ax, key, label in ((axes[0], "rms_n", "RMS over valid steps and channels"),
                           (axes[1], "l2_n", "L2 norm of the 12-D error per step")):
        ax.plot(epochs, [h["train"][key] for h in history], "o-", ms=3, label="train (running, during the epoch)")
        held = [h["held_out"][key] if h["held_out"] else float("nan") for h in history]
        ax.plot(epochs, held, "s-", ms=3, label="held-out (after the epoch)")
        if key == "l2_n":
            ax.axhline(PAPER_L2[0], color="C0", ls=":", lw=1, label="paper: train 0.81 N")
            ax.axhline(PAPER_L2[1], color="C1", ls=":", lw=1, label="paper: held-out 1.1 N")
        ax.set_xlabel("epoch")
        ax.set_ylabel("reconstruction error (N)")
        ax.set_title(label, fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    with replacing(path) as tmp:
        fig.savefig(tmp, format="png", dpi=100)
    plt.close(fig)


def _line(r: Any, epochs: int, eta_s: float | None) -> str:
    held = "-" if r.held_out is None else f"{r.held_out.rms_n:.3f} N"
    eta = "" if eta_s is None else f", ETA {eta_s / 60:.1f} min"
    return (f"epoch {r.epoch}/{epochs}: loss {r.loss:.4f}, reconstruction RMS train {r.train.rms_n:.3f} N, "
            f"held-out {held} ({r.seconds:.1f} s{eta})")


def train_features(args: argparse.Namespace, console: Console) -> int:
    from gws.models.checkpoint import CheckpointError
    from gws.models.training import TrainingData, resume_state, train_autoencoder

    def fail(message: str, code: int = 2) -> int:
        print(f"gws-train: {message}", file=sys.stderr, flush=True)
        return code

    try:
        features = _features(args)
        _check_out(args.out)
        t0 = time.perf_counter()
        data = HapticDataset(args.data, window=features.window)
        split = data.split_by_episode(features.held_out, seed=features.seed)
        if len(split.train) == 0:
            raise ValueError(f"--data {args.data}: {len(data)} interactions, none left for training after holding "
                             f"out {features.held_out:g} of the episodes")
        digest = content_digest(args.data)
        assert data.rate_hz is not None
        tdata = TrainingData(data.haptics, data.controls, data.lengths, split.train, split.test, digest,
                             data.rate_hz, str(args.data))
        resumed = resume_state(args.out, features, tdata)
    except (ConfigError, RecordError, CheckpointError, ValueError) as e:
        return fail(str(e))
    done = 0 if resumed is None else int(resumed[1].get("epoch", 0))
    console.print(f"gws-train features: {args.data}: {len(data)} windows of {data.steps} steps "
                  f"({features.window.describe()}, {data.rate_hz:g} Hz), {len(split.train)} train / "
                  f"{len(split.test)} held out by episode; loaded in {time.perf_counter() - t0:.1f} s; "
                  + (f"continuing {args.out} after epoch {done}" if done else f"into {args.out}"), highlight=False)
    live = console.is_terminal and not args.plain
    n_batches = -(-len(split.train) // int(features.batch))
    todo = max(int(features.epochs) - done, 0) * n_batches
    progress = Progress(TextColumn("[bold]training[/] epoch {task.fields[epoch]}"), BarColumn(),
                        TextColumn("loss {task.fields[loss]}"), TimeElapsedColumn(), TextColumn("ETA"),
                        TimeRemainingColumn(), console=console, disable=not live)
    task: TaskID = progress.add_task("train", total=todo, epoch=f"{done + 1}/{features.epochs}", loss="-")
    started = time.perf_counter()
    seen = [0]
    plotted = [-PLOT_EVERY_S]

    def on_batch(epoch: int, batch: int, n: int, loss: float) -> None:
        progress.update(task, advance=1, epoch=f"{epoch}/{features.epochs}", loss=f"{loss:.4f}")

    def on_epoch(result: Any, meta: dict[str, Any]) -> None:
        seen[0] += 1
        per_epoch = (time.perf_counter() - started) / seen[0]
        eta = per_epoch * (int(features.epochs) - result.epoch)
        if result.epoch == int(features.epochs) or time.perf_counter() - plotted[0] >= PLOT_EVERY_S:
            plot_curve(args.out / CURVE, meta["history"],
                       f"gws-train features: {args.data.name or args.data}, {meta['dataset']['train']} train / "
                       f"{meta['dataset']['held_out']} held-out windows")
            plotted[0] = time.perf_counter()
        progress.console.print(_line(result, int(features.epochs), eta), highlight=False)

    try:
        with progress:
            meta = train_autoencoder(features, tdata, args.out, on_batch=on_batch, on_epoch=on_epoch)
    except KeyboardInterrupt:
        return fail(f"interrupted: {args.out} keeps the last finished epoch; the same command continues", 130)
    except CheckpointError as e:
        return fail(str(e))
    if meta.get("history") and not (args.out / CURVE).exists():
        plot_curve(args.out / CURVE, meta["history"], f"gws-train features: {args.data}")
    m = meta.get("metrics") or {}
    train, held = m.get("train") or {}, m.get("held_out") or {}

    def n(d: dict[str, Any], key: str) -> str:
        return f"{d[key]:.3f} N" if key in d else "-"

    console.print(f"gws-train features: {args.out}: {meta.get('epoch')} epochs in "
                  f"{meta.get('training_seconds', 0.0) / 60:.1f} min; reconstruction error, final weights: RMS "
                  f"train {n(train, 'rms_n')} / held-out {n(held, 'rms_n')}, L2 per step train {n(train, 'l2_n')} / "
                  f"held-out {n(held, 'l2_n')} (paper, L2: {PAPER_L2[0]} / {PAPER_L2[1]} N)", highlight=False)
    return 0


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    console = Console(soft_wrap=True)  # a line is one line, on a terminal or not
    if args.command == "features":
        return train_features(args, console)
    return 2


if __name__ == "__main__":
    sys.exit(main())
