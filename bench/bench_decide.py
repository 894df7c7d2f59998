"""Benchmark of one re-grasp decision (``python bench/bench_decide.py``).

What the tree computes between two grasps (SPEC section 5): H = M_ENC(O) of the grasp's record (its window
built from the GraspRecord, then the encoder), p = M_stability(H), and pi_regrasp(H), on one CPU thread as
the builders set it, with the shipped weights (``policy: ... checkpoint: default``) or the checkpoints
given. Prints the median of each and of the whole step, as a fraction of the 10 ms sensor period (target
of issue 13: at most 0.2, i.e. 2 ms: the decision never holds the robot up by more than a fifth of a sample).
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
import torch
from _timing import median_ms
from bench_encode import synthetic_record

from gws.app.config import add_config_argument, build_policy, load_config
from gws.models.settings import AutoencoderEncoderOptions, LearnedRegraspOptions, LearnedStabilityOptions

TARGET_FRACTION = 0.2
"""Of the sensor period (issue 13)."""


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_config_argument(ap)
    ap.add_argument("--features", default="default", help="features checkpoint (default: the shipped one)")
    ap.add_argument("--stability", default="default", help="stability checkpoint (default: the shipped one)")
    ap.add_argument("--regrasp", default="default", help="re-grasp checkpoint (default: the shipped one)")
    ap.add_argument("--repeats", type=int, default=2000)
    args = ap.parse_args(argv)
    cfg = load_config(args.config)
    cfg = cfg.with_overrides(policy={"encoder": AutoencoderEncoderOptions(checkpoint=args.features),
                                     "stability": LearnedStabilityOptions(checkpoint=args.stability),
                                     "regrasp": LearnedRegraspOptions(checkpoint=args.regrasp)})
    encoder = build_policy(cfg.policy.encoder, cfg)
    stability = build_policy(cfg.policy.stability, cfg)
    regrasp = build_policy(cfg.policy.regrasp, cfg)
    torch.set_num_threads(1)
    period_ms = 1e3 / float(cfg.sensors.rate_hz)
    record = synthetic_record(encoder.rate_hz)
    rng = np.random.default_rng(0)
    h = encoder.encode(record)

    def step() -> None:
        features = encoder.encode(record)
        stability.probability(features, record)
        regrasp.adjustment(features, record, rng)

    parts = {"encode (window + M_ENC)": lambda: encoder.encode(record),
             "M_stability": lambda: stability.probability(h, record),
             "pi_regrasp": lambda: regrasp.adjustment(h, record, rng)}
    print(f"one re-grasp decision, {torch.get_num_threads()} thread, median of {args.repeats} "
          f"({encoder.name}; {stability.name}; {regrasp.name}):")
    for name, fn in parts.items():
        print(f"  {name:24s} {median_ms(fn, args.repeats, warmup=20):.3f} ms")
    total = median_ms(step, args.repeats, warmup=20)
    fraction = total / period_ms
    print(f"  {'the whole step':24s} {total:.3f} ms = {fraction:.3f} of the {period_ms:g} ms sensor period "
          f"(target <= {TARGET_FRACTION:g}: {'met' if fraction <= TARGET_FRACTION else 'NOT met'})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
