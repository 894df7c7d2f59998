"""Benchmark of the whole training (``python bench/bench_train.py --data DIR``).

Runs the three commands that make the learned models, one after the other, as a user would on this
machine (the configured torch threads, one by default; the budget of issue 13 is for 2 cores):

    gws-train features  --data DIR --out OUT/features
    gws-train stability --data DIR --features OUT/features --out OUT/stability
    gws-train regrasp   --data DIR --features OUT/features --out OUT/regrasp

and prints each stage's wall time (loading the dataset and its content digest included) and the total
against the budget of 15 minutes. ``--out`` keeps the checkpoints (default: a temporary folder); the
commands resume, so a ``--out`` that already holds finished checkpoints times nothing: give a new one.
``--config FILE`` as every command (a smaller ``features.epochs`` for a quick look, say).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

from gws.app.train import main as train

BUDGET_MIN = 15.0
"""features + stability + regrasp on 2 cores (issue 13)."""


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", required=True, type=Path, help="a dataset folder (gws-collect --out)")
    ap.add_argument("--out", type=Path, help="where the checkpoints go (default: a temporary folder)")
    ap.add_argument("--config", type=Path, action="append", metavar="FILE", help="laid over config.yaml")
    args = ap.parse_args(argv)
    config = [a for c in args.config or [] for a in ("--config", str(c))]
    with tempfile.TemporaryDirectory() as tmp:
        out = args.out or Path(tmp)
        stages = [["features", "--data", str(args.data), "--out", str(out / "features")]]
        stages += [[net, "--data", str(args.data), "--features", str(out / "features"), "--out", str(out / net)]
                   for net in ("stability", "regrasp")]
        times = {}
        for stage in stages:
            t0 = time.perf_counter()
            code = train([*stage, *config, "--plain"])
            times[stage[0]] = time.perf_counter() - t0
            if code != 0:
                print(f"bench_train: gws-train {stage[0]} exited {code}", file=sys.stderr)
                return code
    total = sum(times.values())
    print("whole training, wall time per stage (loading and the dataset's digest included):")
    for name, s in times.items():
        print(f"  gws-train {name:9s} {s / 60:5.1f} min ({s:.0f} s)")
    print(f"  total               {total / 60:5.1f} min (budget {BUDGET_MIN:g} min: "
          f"{'met' if total <= 60 * BUDGET_MIN else 'NOT met'})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
