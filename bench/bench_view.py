"""Benchmark of the live view's cost (``python bench/bench_view.py``; needs the extra ``viz``).

Runs the same short simulated episode (the touch pipeline on the 5 x 6 x 8 cm box, 3 planned scans, 1,000
particles, at most 2 grasps; episode 0 of seed 2, so every run meets the same object at the same pose) in
one process and one simulated robot, alternately without and with ``--view rerun --save`` (a file in a
temporary folder), in the order off, on, on, off, ... so that a drift of the machine's load falls on both.
It prints each episode's wall time (as ``gws-run`` measures it: set-up, ticks, the view's begin and end),
the medians, and their ratio: target <= 1.10 (the view costs at most 10 % of an episode's wall time).

``--pairs N`` episodes of each kind (default 3); ``--config FILE`` replaces the short settings.
"""

from __future__ import annotations

import argparse
import io
import statistics
import sys
import tempfile
import time
from pathlib import Path

SHORT = """scan: {n_scans: 3, max_scans: 4}
localization: {n_particles: 1000}
policy: {max_trials: 2}
"""
BOX = """name: one-box
objects:
  - name: box
    primitive: {shape: box, size: [0.05, 0.06, 0.08]}
    material: wood
    mass: 0.2
    set: B
"""


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--pairs", type=int, default=3, help="episodes with and without the view (default 3 each)")
    ap.add_argument("--config", type=Path, help="config overlay (default: the short settings above)")
    ap.add_argument("--seed", type=int, default=2)
    args = ap.parse_args(argv)

    from gws.app.config import load_config
    from gws.app.episodes import Interrupt, run_episode
    from gws.app.view import LiveView, open_recording
    from gws.app.wiring import episode_rng, open_session

    with tempfile.TemporaryDirectory(prefix="gws-bench-view-") as tmp:
        cfg_path = args.config
        if cfg_path is None:
            cfg_path = Path(tmp) / "short.yaml"
            cfg_path.write_text(SHORT)
        objects = Path(tmp) / "box.yaml"
        objects.write_text(BOX)
        cfg = load_config(cfg_path)
        session = open_session(cfg, sim=True, gui=False, seed=args.seed, objects=str(objects))
        viewer = LiveView(open_recording(Path(tmp) / "bench.rrd"), cfg.workspace)
        times: dict[bool, list[float]] = {False: [], True: []}
        order = [k % 4 in (1, 2) for k in range(2 * args.pairs)]  # off, on, on, off, off, on, ...
        try:
            session.start()
            run_episode(session, cfg, 0, episode_rng(args.seed, 0), False, Interrupt(), io.StringIO())  # warm-up
            for with_view in order:
                t = time.monotonic()
                summary, _ = run_episode(session, cfg, 0, episode_rng(args.seed, 0), False, Interrupt(),
                                         io.StringIO(), viewer=viewer if with_view else None)
                times[with_view].append(summary.wall_time_s)
                print(f"{'with' if with_view else 'without'} the view: {summary.wall_time_s:.2f} s wall "
                      f"({summary.sim_time_s:.1f} s simulated, {summary.outcome}; {time.monotonic() - t:.2f} s "
                      "with the summary)", flush=True)
        finally:
            viewer.close()
            session.close()
        size = (Path(tmp) / "bench.rrd").stat().st_size
    off, on = statistics.median(times[False]), statistics.median(times[True])
    print(f"median wall time per episode: {off:.2f} s without the view, {on:.2f} s with it; "
          f"ratio {on / off:.3f} (target <= 1.10); recording {size / 2**20:.1f} MiB for {args.pairs} episodes")
    return 0


if __name__ == "__main__":
    sys.exit(main())
