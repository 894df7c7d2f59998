"""Running episodes from Python: the pipeline on the simulated robot, with a callback per tick and per trial.

    python examples/run_episodes.py [--episodes N] [--seed S]

The configuration is the shipped one with a few keys changed (as ``--set`` would change them) so that an
episode takes seconds: three planned scans, 1,000 particles, at most two grasps.
"""

from __future__ import annotations

import argparse
import sys

import gws

SHORT = ["scan.n_scans=3", "scan.max_scans=4", "localization.n_particles=1000", "policy.max_trials=2"]
"""Short settings for a quick look (the defaults make the paper's episodes: 6 scans, 5,000 particles, 4 grasps)."""


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=int, default=1)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    cfg = gws.load_config(overrides=SHORT)

    def on_tick(tick: gws.Tick) -> None:
        if tick.count % 1000 == 0:  # the tree ticks at run.tick_hz (100 Hz) of robot time
            print(f"  episode {tick.episode}: {tick.count} ticks, {tick.time_s:.1f} s of robot time, "
                  f"tree {tick.root.status.value}")

    def on_trial(trial: gws.Trial) -> None:
        t = trial.trace
        p = "-" if t.get("p") is None else f"{t['p']:.2f}"
        samples = 0 if trial.record is None else trial.record.haptics.shape[0]
        print(f"  episode {trial.episode} trial {trial.index}: {t.get('mode', '?')} grasp, p = {p}, "
              f"{t.get('decision') or 'no decision'}; {samples} tactile samples")

    result = gws.run_episodes(cfg, args.episodes, args.seed, on_tick=on_tick, on_trial=on_trial)
    for s in result.summaries:
        err = "-" if s.localization_error_m is None else f"{100 * s.localization_error_m:.1f} cm"
        print(f"episode {s.episode}: {s.object}: {s.outcome} after {s.trials} grasp(s), localization error {err}")
    totals = result.totals
    print(f"success rate {totals['success_rate']:.2f} over {totals['episodes']} episode(s)"
          + (f"; stopped: {result.reason}" if result.reason else ""))
    return result.exit_code


if __name__ == "__main__":
    sys.exit(main())
