"""Benchmark of the haptic features (``python bench/bench_encode.py``).

* Encode latency: H of one window on one CPU thread, as the tree's Encode node computes it live (the
  window built from a GraspRecord, then M_ENC), and M_ENC alone; the median over many repeats against the
  target of issue 12 (at most 1 ms).
* With ``--data DIR``: the training time per epoch of ``gws-train features`` (the real loop: batches,
  held-out error, checkpoint) on that dataset, or on ``--files N`` of its shards, at 90 steps (the
  default: downsampled by 2) and, with ``--compare-steps``, at 180 (no downsampling), extrapolated to
  ``--full`` windows (the default dataset: 7,554) and to the configured number of epochs.

``--checkpoint DIR`` times a trained encoder (the latency does not depend on the weights: without it, an
untrained one of the ``features:`` sizes). ``--config FILE`` as every command.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
from _timing import median_ms

from gws.app.config import add_config_argument, load_config
from gws.data.dataset import HapticDataset, dataset_files
from gws.hal.types import GraspPose, GripperMode
from gws.models.autoencoder import ConditionalAutoencoder
from gws.models.encoder import FeatureEncoder
from gws.models.training import TrainingData, train_autoencoder
from gws.skills.interaction import GraspRecord

TARGET_MS = 1.0
"""Encode one window on one thread (issue 12)."""
BUDGET_MIN = 15.0
"""The whole feature training on 2 cores (issue 12)."""


def synthetic_record(rate: float = 100.0) -> GraspRecord:
    """A 3.3 s record shaped like a grasp's: approach 0.3 s, close 1.5 s, lift 1.0 s, hold 0.5 s."""
    rng = np.random.default_rng(0)
    n = int(3.3 * rate)
    t = (np.arange(n) + 0.17) / rate
    controls = np.zeros((n, 4), np.float32)
    controls[:, 0] = 1
    controls[:, 1:] = np.clip((t[:, None] - 0.3) * 300, 0, 120)
    haptics = rng.normal(0, 0.2, (n, 12)).astype(np.float32) + (t[:, None] > 0.6) * 8
    events = {"approach": 0.0, "close": 0.3, "lift": 1.8, "hold": 2.8, "end": 3.3}
    return GraspRecord(pose=GraspPose(0.7, 0.0, 0.85, 0.0), mode=GripperMode.BASIC, t=t, haptics=haptics,
                       controls=controls, events=events, success=True)


def bench_latency(encoder: FeatureEncoder, repeats: int) -> None:
    torch.set_num_threads(1)
    record = synthetic_record(encoder.rate_hz)
    live = median_ms(lambda: encoder.encode(record), repeats, warmup=20)
    from gws.models.window import window_record

    w = window_record(record, encoder.window, encoder.rate_hz)
    h, c, n = w.haptics[None], w.controls[None], np.array([w.length])
    net = median_ms(lambda: encoder.encode_batch(h, c, n), repeats, warmup=20)
    print(f"encode one window ({encoder.steps} steps, hidden {encoder.model.hidden}, H {encoder.latent}-D), "
          f"1 thread, median of {repeats}:")
    print(f"  live (window from the record + M_ENC): {live:.3f} ms = {live / TARGET_MS:.2f} x the {TARGET_MS:g} ms "
          f"target ({'met' if live <= TARGET_MS else 'NOT met'})")
    print(f"  M_ENC alone:                           {net:.3f} ms")


def bench_epoch(data_dir: Path, files: int | None, features, steps_variants: list[int], full: int,  # noqa: ANN001
                threads: int) -> None:
    paths = dataset_files(data_dir)
    if files:
        paths = paths[:: max(1, len(paths) // files)][:files]
    for ds in steps_variants:
        cfg = dataclasses.replace(features, window=dataclasses.replace(features.window, downsample=ds), epochs=1,
                                  threads=threads)
        t0 = time.perf_counter()
        d = HapticDataset(paths, window=cfg.window)
        load_s = time.perf_counter() - t0
        split = d.split_by_episode(cfg.held_out, seed=cfg.seed)
        assert d.rate_hz is not None
        data = TrainingData(d.haptics, d.controls, d.lengths, split.train, split.test, "bench", d.rate_hz)
        with tempfile.TemporaryDirectory() as tmp:
            meta = train_autoencoder(cfg, data, Path(tmp))
        epoch_s = meta["history"][0]["seconds"]
        per_window = epoch_s / len(d)
        full_epoch = per_window * full
        total = full_epoch * features.epochs / 60
        print(f"  {d.steps:3d} steps: {len(d)} windows ({len(split.train)} train) of {len(paths)} files, loaded in "
              f"{load_s:.1f} s; one epoch {epoch_s:.1f} s = {1000 * per_window:.2f} ms per window -> "
              f"{full_epoch:.0f} s per epoch of {full} windows, {features.epochs} epochs {total:.1f} min "
              f"(budget {BUDGET_MIN:g} min: {'met' if total <= BUDGET_MIN else 'NOT met'})")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="encode latency and training time per epoch of the haptic features")
    add_config_argument(ap)
    ap.add_argument("--checkpoint", type=Path, help="a gws-train features checkpoint (default: untrained)")
    ap.add_argument("--repeats", type=int, default=2000)
    ap.add_argument("--data", type=Path, help="a dataset folder: time a training epoch on it")
    ap.add_argument("--files", type=int, help="only this many of its shards, spread over it")
    ap.add_argument("--compare-steps", action="store_true", help="also time 180 steps (no downsampling)")
    ap.add_argument("--full", type=int, default=7554, help="windows of the full dataset, for the extrapolation")
    ap.add_argument("--threads", type=int, default=2, help="torch threads for the training epoch")
    args = ap.parse_args(argv)
    features = load_config(args.config).features
    if args.checkpoint:
        encoder = FeatureEncoder.load(args.checkpoint)
    else:
        torch.manual_seed(0)
        model = ConditionalAutoencoder.from_config(features)
        encoder = FeatureEncoder(model, features.window, 100.0, {}, "untrained")
    bench_latency(encoder, args.repeats)
    if args.data:
        print(f"training time per epoch, {args.threads} threads (hidden {features.hidden}, batch {features.batch}):")
        variants = [features.window.downsample]
        if args.compare_steps and features.window.downsample != 1:
            variants.append(1)
        bench_epoch(args.data, args.files, features, variants, args.full, args.threads)
    return 0


if __name__ == "__main__":
    sys.exit(main())
