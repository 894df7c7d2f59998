"""How hard the simulated grasps press: the figures behind the OptoForce overload timeout and the implausible-force
limit (docs/reliability.md#fault-drills, hal/limits.py ``IMPLAUSIBLE_FORCE_N``).

``python docs/reliability/saturation.py --data DIR`` reads every interaction of a dataset (``gws-collect --out
DIR``) and prints the largest fingertip force magnitude, and the share of interactions in which some finger
holds an axis at or beyond the DAQ's saturation (int16 counts at 400 counts/N: 81.9 N) for at least 0.5 s,
1 s and 2 s without a break (the overload a real DAQ would flag that long).
"""

from __future__ import annotations

import argparse

import numpy as np

from gws.data.dataset import dataset_files
from gws.data.records import read_episodes

SATURATION_N = 32767 / 400.0
HOLDS_S = (0.5, 1.0, 2.0)


def longest_run(flags: np.ndarray) -> int:
    """The longest run of True in a 1-D bool array."""
    if not flags.any():
        return 0
    edges = np.diff(np.concatenate([[0], flags.astype(np.int8), [0]]))
    return int((np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)).max())


def main() -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--data", required=True, help="a dataset folder (gws-collect --out DIR)")
    args = ap.parse_args()
    runs_s: list[float] = []
    largest = 0.0
    for path in dataset_files(args.data):
        for ep in read_episodes(path):
            for it in ep["interactions"]:
                h = np.asarray(it["haptics"], dtype=np.float64).reshape(-1, 3, 4)
                if not len(h):
                    continue
                largest = max(largest, float(h[:, :, 0].max()))
                saturated = (np.abs(h[:, :, 1:]) >= SATURATION_N).any(axis=2)  # (T, finger)
                period = float(np.median(np.diff(it["t"]))) if len(h) > 1 else 0.0  # the samples' spacing
                runs_s.append(max(longest_run(saturated[:, f]) for f in range(3)) * period)
    runs = np.asarray(runs_s)
    print(f"{len(runs):,} interactions; the largest fingertip force {largest:.0f} N")
    for hold in HOLDS_S:
        share = 100 * np.mean(runs >= hold - 1e-9)
        print(f"an axis saturated (>= {SATURATION_N:.1f} N) for >= {hold:g} s: {share:.2f} %")


if __name__ == "__main__":
    main()
