"""``gws-train``: trains the learned models from a collected dataset.

``gws-train features --data DIR --out CKPT_DIR`` trains the conditional auto-encoder (the ``features:``
section of the config; ``--window lift`` for the paper's with-lift window, the second auto-encoder of
``gws-eval perception --features-with-lift``) on every interaction of DIR, the episodes split by
``features.held_out`` for the held-out reconstruction error. After every epoch CKPT_DIR holds a
checkpoint (``weights.safetensors``, ``meta.json``) and ``training_curve.png``; the same command started
again continues from the last epoch, and a CKPT_DIR holding another configuration's or dataset's
checkpoint is refused. The training is seeded and deterministic on the CPU (:mod:`gws.models.training`).

``gws-train stability --data DIR --features CKPT --out DIR2`` trains M_stability and ``gws-train regrasp
--data DIR --features CKPT --out DIR3`` pi_regrasp (the ``decisions:`` section) on the features H that the
encoder of the ``gws-train features`` checkpoint CKPT (``default``: the shipped one) gives every window of
DIR, computed once; the episodes are split by ``decisions.<net>.held_out`` (with the features' seed and
fraction, the features' own held-out episodes). Stability: every labelled interaction (a grasp let go
before the lift has no label), label = its success; the p_threshold is chosen on the held-out episodes.
Re-grasp: every labelled re-grasp, x = H of the grasp it adjusted, the bins of the adjustment applied,
y = its success. Same conventions: a checkpoint and ``training_curve.png`` after every epoch, resumed when
started again, a folder of another run refused (:mod:`gws.models.decision_training`).

Exit status: 0 done, 2 bad input (configuration, dataset, checkpoint folder; nothing is written), 130
interrupted (the last epoch's checkpoint is kept).
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import shlex
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console
from rich.progress import BarColumn, Progress, TaskID, TextColumn, TimeElapsedColumn, TimeRemainingColumn

from gws.app.config import ConfigError, add_config_options, build_dataclass, load_config, non_negative_int
from gws.app.console import make_console
from gws.config.atomic import replacing
from gws.data.dataset import HapticDataset, content_digest
from gws.data.records import RecordError


def joined_digest(paths: list[Path]) -> str:
    """The content digest of one dataset, or of several joined (a digest of theirs, in the order given)."""
    if len(paths) == 1:
        return content_digest(paths[0])
    return hashlib.md5("+".join(content_digest(p) for p in paths).encode()).hexdigest()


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
    add_config_options(f)
    f.add_argument("--epochs", type=int, help="features.epochs")
    f.add_argument("--seed", type=non_negative_int, help="features.seed (initial weights, batch order, held-out split)")
    f.add_argument("--held-out", type=float, help="features.held_out: the fraction of episodes held out")
    f.add_argument("--threads", type=int, help="features.threads: torch CPU threads")
    f.add_argument("--window", choices=tuple(WINDOW_CHOICES),
                   help="features.window: pre-lift (approach to lift, the default: what stability uses) or lift "
                        "(a fixed 4.0 s from the approach, the lift included, as the paper's window was: the second "
                        "auto-encoder that gws-eval perception --features-with-lift takes); the downsampling stays the "
                        "config's")
    f.add_argument("--plain", action="store_true", help="plain lines, no progress bar (also off a terminal)")
    _add_fine_tuning(f, "features")
    for name, what in (("stability", "M_stability: the probability that a grasp holds, from its H"),
                       ("regrasp", "pi_regrasp: the re-grasp adjustment's bins, from the H of the grasp before")):
        d = sub.add_parser(name, help=what, description=f"Trains {what} (decisions.{name}); resumable.")
        d.add_argument("--data", required=True, type=Path, action="append",
                       help="a dataset folder (gws-collect --out) or record file; repeatable: the datasets are joined")
        d.add_argument("--features", required=True,
                       help="the gws-train features checkpoint whose encoder gives H (default: the shipped one)")
        d.add_argument("--out", required=True, type=Path, help="the checkpoint folder (created; an existing one "
                                                                 "of the same run is continued)")
        add_config_options(d)
        d.add_argument("--epochs", type=int, help=f"decisions.{name}.epochs")
        d.add_argument("--seed", type=non_negative_int,
                       help=f"decisions.{name}.seed (initial weights, batch order, held-out split)")
        d.add_argument("--held-out", type=float, help=f"decisions.{name}.held_out: the fraction of episodes held out")
        d.add_argument("--threads", type=int, help=f"decisions.{name}.threads: torch CPU threads")
        d.add_argument("--plain", action="store_true", help="plain lines, no progress bar (also off a terminal)")
        _add_fine_tuning(d, name)
    return ap.parse_args(argv)


def _add_fine_tuning(p: argparse.ArgumentParser, kind: str) -> None:
    p.add_argument("--init", nargs="?", const="default", metavar="CKPT",
                   help=f"fine-tune: start from this {kind} checkpoint's weights (alone: the shipped ones) instead of "
                        "random ones; the same architecture is required")
    p.add_argument("--mix", type=Path, metavar="DIR",
                   help="also train on this dataset (e.g. simulated grasps beside a robot's own): about --mix-ratio "
                        "of its interactions per training interaction of --data, whole episodes; the held-out "
                        "episodes are --data's alone")
    p.add_argument("--mix-ratio", type=float, default=1.0, metavar="R",
                   help="--mix interactions per training interaction of --data (default 1.0)")


def _mixed(paths: list[Path], args: argparse.Namespace, held_out: float, seed: int,
           window: Any) -> tuple[HapticDataset, Any, str, str]:
    """(dataset, split, content digest, label) of ``paths`` alone, or mixed with ``--mix`` by ``--mix-ratio``
    (:func:`gws.data.dataset.mixed_split`; the digest then names the mix and the ratio too)."""
    from gws.data.dataset import mixed_split

    if args.mix is None:
        data = HapticDataset(paths if len(paths) > 1 else paths[0], window=window)
        return data, data.split_by_episode(held_out, seed=seed), joined_digest(paths), ", ".join(map(str, paths))
    data = HapticDataset([*paths, args.mix], window=window)
    split = mixed_split(data, data.part < len(paths), held_out, seed, args.mix_ratio)
    digest = hashlib.md5(f"{joined_digest([*paths, args.mix])}|mix {args.mix_ratio!r}".encode()).hexdigest()
    label = f"{', '.join(map(str, paths))} + {args.mix} (mix ratio {args.mix_ratio:g})"
    return data, split, digest, label


def _overridden(section: Any, name: str, args: argparse.Namespace) -> Any:
    """A config section with the command line's overrides, each checked like a config value."""
    overrides = {k: v for k, v in (("epochs", args.epochs), ("seed", args.seed), ("held_out", args.held_out),
                                   ("threads", args.threads)) if v is not None}
    for key, value in overrides.items():
        build_dataclass(type(section), {key: value}, name, f"--{key.replace('_', '-')}")
    return dataclasses.replace(section, **overrides)


WINDOW_CHOICES = {"pre-lift": "PRE_LIFT", "lift": "WITH_LIFT"}
"""``gws-train features --window``: the named window of :mod:`gws.models.window`."""


def _features(args: argparse.Namespace) -> Any:
    """The features: section with the command line's overrides (``--window``: the named window, at the
    config's downsampling)."""
    features = _overridden(load_config(args.config, overrides=args.set).features, "features", args)
    if getattr(args, "window", None):
        from gws.models import window as windows

        spec = getattr(windows, WINDOW_CHOICES[args.window])
        features = dataclasses.replace(features, window=dataclasses.replace(
            spec, downsample=features.window.downsample))
    return features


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
    _save_figure(fig, title, path)


def _save_figure(fig: Any, title: str, path: Path) -> None:
    """The training curve's figure with its title, written atomically as PNG, then closed."""
    import matplotlib.pyplot as plt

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


class EpochReporter:
    """A training's live progress (a bar per batch) and, per epoch, its line and (every ``PLOT_EVERY_S``, and
    at the last epoch) its curve: the features' and the decision nets' trainings alike. ``plot(meta)`` draws
    the curve; ``line(result, epochs, eta_s)`` is the epoch's text."""

    def __init__(self, console: Console, label: str, live: bool, epochs: int, done: int, n_batches: int,
                 plot: Callable[[dict[str, Any]], None], line: Callable[[Any, int, float], str]) -> None:
        self.epochs, self.plot, self.line = epochs, plot, line
        self.progress = Progress(TextColumn(f"[bold]{label}[/] epoch {{task.fields[epoch]}}"), BarColumn(),
                                 TextColumn("loss {task.fields[loss]}"), TimeElapsedColumn(), TextColumn("ETA"),
                                 TimeRemainingColumn(), console=console, disable=not live)
        self.task: TaskID = self.progress.add_task("train", total=max(epochs - done, 0) * n_batches,
                                                   epoch=f"{done + 1}/{epochs}", loss="-")
        self.started, self.seen, self.plotted = time.perf_counter(), 0, -PLOT_EVERY_S

    def on_batch(self, epoch: int, batch: int, n: int, loss: float) -> None:
        self.progress.update(self.task, advance=1, epoch=f"{epoch}/{self.epochs}", loss=f"{loss:.4f}")

    def on_epoch(self, result: Any, meta: dict[str, Any]) -> None:
        self.seen += 1
        eta = (time.perf_counter() - self.started) / self.seen * (self.epochs - result.epoch)
        if result.epoch == self.epochs or time.perf_counter() - self.plotted >= PLOT_EVERY_S:
            self.plot(meta)
            self.plotted = time.perf_counter()
        self.progress.console.print(self.line(result, self.epochs, eta), highlight=False)


def train_features(args: argparse.Namespace, console: Console) -> int:
    from gws.models.checkpoint import CheckpointError, resolve_checkpoint
    from gws.models.training import KIND, TrainingData, initial_weights, resume_state, train_autoencoder

    def fail(message: str, code: int = 2) -> int:
        print(f"gws-train: {message}", file=sys.stderr, flush=True)
        return code

    try:
        features = _features(args)
        _check_out(args.out)
        t0 = time.perf_counter()
        data, split, digest, label = _mixed([args.data], args, features.held_out, features.seed, features.window)
        if len(split.train) == 0:
            raise ValueError(f"--data {args.data}: {len(data)} interactions, none left for training after holding "
                             f"out {features.held_out:g} of the episodes")
        assert data.rate_hz is not None
        tdata = TrainingData(data.haptics, data.controls, data.lengths, split.train, split.test, digest,
                             data.rate_hz, label)
        init = (initial_weights(resolve_checkpoint(args.init, "features"), KIND, features.architecture())
                if args.init else None)
        resumed = resume_state(args.out, features, tdata, init)
    except (ConfigError, RecordError, CheckpointError, ValueError) as e:
        return fail(str(e))
    done = 0 if resumed is None else int(resumed[1].get("epoch", 0))
    console.print(f"gws-train features: {label}: {len(data)} windows of {data.steps} steps "
                  f"({features.window.describe()}, {data.rate_hz:g} Hz), {len(split.train)} train / "
                  f"{len(split.test)} held out by episode; loaded in {time.perf_counter() - t0:.1f} s; "
                  + (f"from {init.path} ({init.digest[:12]}); " if init else "")
                  + (f"continuing {args.out} after epoch {done}" if done else f"into {args.out}"), highlight=False)
    def plot(meta: dict[str, Any]) -> None:
        plot_curve(args.out / CURVE, meta["history"],
                   f"gws-train features: {args.data.name or args.data}, {meta['dataset']['train']} train / "
                   f"{meta['dataset']['held_out']} held-out windows")

    report = EpochReporter(console, "training", console.is_terminal and not args.plain, int(features.epochs), done,
                           -(-len(split.train) // int(features.batch)), plot, _line)
    try:
        with report.progress:
            meta = train_autoencoder(features, tdata, args.out, init=init, on_batch=report.on_batch,
                                     on_epoch=report.on_epoch)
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


def plot_decision_curve(path: Path, history: list[dict[str, Any]], title: str, accuracy: bool) -> None:
    """Training and held-out loss per epoch (and the held-out accuracy at 0.5) as a PNG, atomically."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    epochs = [h["epoch"] for h in history]
    fig, axes = plt.subplots(1, 2 if accuracy else 1, figsize=(10 if accuracy else 5.5, 4), squeeze=False)
    ax = axes[0][0]
    ax.plot(epochs, [h["loss"] for h in history], "o-", ms=3, label="train (running, during the epoch)")
    ax.plot(epochs, [h["held_out"]["loss"] if h["held_out"] else float("nan") for h in history], "s-", ms=3,
            label="held-out (after the epoch)")
    ax.set_xlabel("epoch")
    ax.set_ylabel("loss (binary cross-entropy" + (")" if accuracy else ", summed over the 4 dimensions)"))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    if accuracy:
        ax = axes[0][1]
        ax.plot(epochs, [h["held_out"]["accuracy"] if h["held_out"] else float("nan") for h in history], "s-", ms=3,
                color="C1", label="held-out accuracy at p > 0.5")
        ax.set_xlabel("epoch")
        ax.set_ylabel("accuracy")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    _save_figure(fig, title, path)


def _decision_line(r: Any, epochs: int, eta_s: float | None) -> str:
    held = "-" if r.held_out is None else f"{r.held_out['loss']:.4f}"
    if r.held_out is not None and "accuracy" in r.held_out:
        held += f", accuracy at 0.5 {r.held_out['accuracy']:.3f}"
    eta = "" if eta_s is None else f", ETA {eta_s / 60:.1f} min"
    return f"epoch {r.epoch}/{epochs}: loss {r.loss:.4f}, held-out {held} ({r.seconds:.1f} s{eta})"


def train_decision_net(args: argparse.Namespace, console: Console, argv: list[str]) -> int:
    """gws-train stability / regrasp (module doc)."""
    from gws.models.checkpoint import CheckpointError, resolve_checkpoint
    from gws.models.decision_training import (
        KINDS,
        make_net,
        regrasp_data,
        resume_decision,
        stability_data,
        summary,
        train_decision,
    )
    from gws.models.encoder import FeatureEncoder
    from gws.models.training import configure_torch, initial_weights
    from gws.models.window import same_rate

    name = args.command
    kind = KINDS[name]

    def fail(message: str, code: int = 2) -> int:
        print(f"gws-train: {message}", file=sys.stderr, flush=True)
        return code

    try:
        cfg = load_config(args.config, overrides=args.set)
        paths = list(args.data)
        net_cfg = _overridden(getattr(cfg.decisions, name), f"decisions.{name}", args)
        _check_out(args.out)
        features_dir = resolve_checkpoint(args.features, "features")
        try:
            encoder = FeatureEncoder.load(features_dir)
        except CheckpointError as e:
            raise CheckpointError(f"--features {args.features}: {e}") from None
        t0 = time.perf_counter()
        data, split, digest, label = _mixed(paths, args, net_cfg.held_out, net_cfg.seed, encoder.window)
        assert data.rate_hz is not None
        if not same_rate(data.rate_hz, encoder.rate_hz):
            raise ValueError(f"--data {label}: sampled at {data.rate_hz:g} Hz, the features checkpoint "
                             f"{features_dir} was trained at {encoder.rate_hz:g} Hz: expected one rate")
        init = (initial_weights(resolve_checkpoint(args.init, name), kind,
                                make_net(kind, net_cfg, encoder.latent).architecture()) if args.init else None)
        load_s = time.perf_counter() - t0
        configure_torch(net_cfg.threads)
        t1 = time.perf_counter()
        H = encoder.encode_batch(data.haptics, data.controls, data.lengths)
        encode_s = time.perf_counter() - t1
        fmeta = encoder.meta
        same_split = (fmeta.get("dataset", {}).get("digest") == digest
                      and fmeta.get("config", {}).get("seed") == net_cfg.seed
                      and fmeta.get("config", {}).get("held_out") == net_cfg.held_out)
        features_info = {"digest": encoder.weights_digest, "source": str(args.features),
                         "path": str(features_dir), "latent": encoder.latent,
                         "window": dataclasses.asdict(encoder.window), "rate_hz": encoder.rate_hz,
                         "trained_on": fmeta.get("dataset", {}).get("digest"),
                         "held_out_episodes_are_the_features_own": bool(same_split)}
        if name == "stability":
            tdata = stability_data(H, data.success, split.train, split.test, digest, features_info, label,
                                   labelled=data.labelled)
        else:
            tdata = regrasp_data(H, data.success, data.previous, data.adjustment, split.train, split.test, digest,
                                 features_info, label, labelled=data.labelled)
        if len(tdata.train) == 0:
            unit = "re-grasps" if name == "regrasp" else "samples"
            raise ValueError(f"--data {label}: {len(tdata.labels)} {unit}, none left for training after holding "
                             f"out {net_cfg.held_out:g} of the episodes")
        tdata.info.update({"episodes": int(len(data.episode_ids)),
                           "held_out_episodes": int(len(np.unique(data.episode[split.test])))})
        resumed = resume_decision(kind, args.out, net_cfg, tdata, init)
    except (ConfigError, RecordError, CheckpointError, ValueError) as e:
        return fail(str(e))
    done = 0 if resumed is None else int(resumed[1].get("epoch", 0))
    what = "re-grasps (H of the grasp before)" if name == "regrasp" else "interactions"
    own = " (the features' own)" if same_split else ""
    console.print(f"gws-train {name}: {label}: {len(tdata.labels)} {what}, {len(tdata.train)} train / "
                  f"{len(tdata.held_out)} held out by episode{own}; "
                  f"success rate {float(np.mean(tdata.labels)):.3f}; loaded in {load_s:.1f} s, H "
                  f"({encoder.latent}-D, {features_dir}) in {encode_s:.1f} s; "
                  + (f"from {init.path} ({init.digest[:12]}); " if init else "")
                  + (f"continuing {args.out} after epoch {done}" if done else f"into {args.out}"), highlight=False)
    title = (f"gws-train {name}: {label}, {len(tdata.train)} train / {len(tdata.held_out)} "
             "held out")
    report = EpochReporter(console, name, console.is_terminal and not args.plain, int(net_cfg.epochs), done,
                           -(-len(tdata.train) // int(net_cfg.batch)),
                           lambda meta: plot_decision_curve(args.out / CURVE, meta["history"], title,
                                                            name == "stability"), _decision_line)

    extra = {"command": shlex.join(["gws-train", *argv]), "config_source": cfg.source,
             "timing": {"load_s": load_s, "encode_s": encode_s}}
    try:
        with report.progress:
            meta = train_decision(kind, net_cfg, tdata, args.out, extra_meta=extra, init=init,
                                  on_batch=report.on_batch, on_epoch=report.on_epoch)
    except KeyboardInterrupt:
        return fail(f"interrupted: {args.out} keeps the last finished epoch; the same command continues", 130)
    except CheckpointError as e:
        return fail(str(e))
    if meta.get("history") and not (args.out / CURVE).exists():
        plot_decision_curve(args.out / CURVE, meta["history"], title, name == "stability")
    console.print(f"gws-train {name}: {args.out}: {meta.get('epoch')} epochs in "
                  f"{meta.get('training_seconds', 0.0):.1f} s; {summary(kind, meta)}", highlight=False)
    return 0


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parse_args(argv)
    console = make_console()
    if args.command == "features":
        return train_features(args, console)
    if args.command in ("stability", "regrasp"):
        return train_decision_net(args, console, argv)
    return 2


if __name__ == "__main__":
    sys.exit(main())
