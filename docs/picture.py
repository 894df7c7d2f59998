"""The README's picture: one simulated episode of the pipeline on the defaults, its belief and its grasps.

    python docs/picture.py                 # writes docs/img/episode.png
    python docs/picture.py --seed 4 --out /tmp/episode.png

Runs ``gws-run --sim`` on the validation objects (never the test objects) for up to ``--tries`` episodes
from ``--seed``, keeps the run record in a temporary folder, and draws the first episode that needed a
re-grasp and then held (else the first one) with :func:`gws.app.plots.plot_episode_overview`. Re-make it
when the simulator, the defaults or the shipped weights change.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

DOCS = Path(__file__).resolve().parent


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--tries", type=int, default=6, help="episodes run at most (default 6)")
    ap.add_argument("--out", type=Path, default=DOCS / "img" / "episode.png")
    args = ap.parse_args(argv)

    from gws.app.config import load_config
    from gws.app.plots import plot_episode_overview
    from gws.app.run import main as run_main
    from gws.data.records import read_episodes

    cfg = load_config()
    with tempfile.TemporaryDirectory() as tmp:
        code = run_main(["--sim", "--objects", "validation", "--episodes", str(args.tries), "--seed", str(args.seed),
                         "--plain", "--record-dir", tmp])
        if code:
            raise SystemExit(f"picture.py: gws-run exited with {code}")
        records = sorted(Path(tmp).glob("*/episodes.h5"))
        episodes = list(read_episodes(records[-1]))
    chosen = next((e for e in episodes if e["success"] and len(e["interactions"]) > 1), episodes[0])
    title = (f"gws-run --sim --objects validation --seed {args.seed}, episode {chosen['id']}: {chosen['object_name']} "
             f"({chosen['object_material'].replace('_', ' ')}), {'held' if chosen['success'] else 'not held'}")
    plot_episode_overview(args.out, chosen, cfg.workspace.center, cfg.workspace.size, title=title)
    print(f"wrote {args.out} (episode {chosen['id']} of {len(episodes)})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
