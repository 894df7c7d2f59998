"""Reading a dataset for one's own model: the grasp interactions as fixed-length numpy windows.

    python examples/read_dataset.py [DIR]

DIR is a dataset folder (``gws-collect --out DIR``) or a record file (a gws-run ``episodes.h5``); without
one, a tiny dataset (about 15 interactions of three objects, seconds) is collected into a temporary folder
first. The model here is a least-squares line on each window's mean absolute forces, success or not: the
place for a lab's own. ``data.torch(indices)`` gives the same windows as a torch Dataset.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

import gws
from gws.data.dataset import HapticDataset

TINY = {"collect": {"set1": {"only": ["lego-brick", "jenga-block"], "grasps": [2, 3], "regrasps": [1, 1]},
                    "set2": {"only": ["plush-roll"], "grasps": [2, 2], "regrasps": [2, 3]}, "shard_episodes": 1},
        "grasp": {"close_s": 0.8, "lift_s": 0.5, "hold_s": 0.2, "lift_height": 0.1},
        "camera": {"type": "sim", "width": 64, "height": 48}}
"""A collection plan of about 15 interactions with short grasps."""


def collect_tiny(out: Path) -> Path:
    from gws.app.collection import collect

    result = collect(gws.load_config(overrides=TINY), out, seed=0, workers=1)
    print(f"collected {result.interactions} interactions into {out}")
    return out


def main(argv: list[str]) -> int:
    with tempfile.TemporaryDirectory(prefix="gws-example-") as tmp:
        path = Path(argv[0]) if argv else collect_tiny(Path(tmp) / "data")
        data = HapticDataset(path)
        print(f"{len(data)} interactions of {len(set(data.objects))} objects at {data.rate_hz:g} Hz: haptics "
              f"{data.haptics.shape} (N, steps, 12 force channels), controls {data.controls.shape}, "
              f"success rate {data.success.mean():.2f}")
        split = data.split_by_episode(held_out=0.3, seed=0)
        # one's own model: mean |force| per channel over each window's valid steps, a least-squares line
        steps = np.arange(data.steps)[None, :, None] < data.lengths[:, None, None]
        x = np.abs(data.haptics * steps).sum(axis=1) / np.maximum(data.lengths, 1)[:, None]
        x = np.hstack([x, np.ones((len(x), 1), np.float32)])
        w, *_ = np.linalg.lstsq(x[split.train], data.success[split.train] * 2 - 1, rcond=None)
        predicted = x[split.test] @ w > 0
        print(f"held-out episodes: {len(split.test)} interactions, accuracy "
              f"{np.mean(predicted == (data.success[split.test] > 0.5)):.2f} (a baseline, not the paper's model)")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
