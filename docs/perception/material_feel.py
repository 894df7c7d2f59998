"""What the fingertips feel of each material before the lift, over every interaction of a dataset folder.

    python docs/perception/material_feel.py DIR

Per material: the peak and the settled (last 0.1 s) summed fingertip force, the final mean finger
position (0-255) and the force chatter, in the pre-lift window (approach to lift), mean and spread.
"""

from __future__ import annotations

import json
import sys
from collections import defaultdict
from pathlib import Path

import h5py
import numpy as np

KEYS = ("peak_N", "settled_N", "final_position", "chatter_N")


def main(folder: str) -> None:
    rows: dict[str, dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
    for f in sorted(Path(folder).glob("*.h5")):
        with h5py.File(f, "r") as h:
            for eid in h["episodes"]:
                g = h["episodes"][eid]
                material = str(g.attrs["object_material"])
                for j in g["interactions"]:
                    ig = g["interactions"][j]
                    t = ig["t"][()]
                    if t.size == 0:
                        continue
                    events = json.loads(ig.attrs["events"])
                    window = (t >= events["approach"]) & (t < events["lift"])
                    total = ig["haptics"][()][window][:, 0::4].sum(axis=1)
                    fingers = ig["controls"][()][window][:, 1:4]
                    r = rows[material]
                    r["peak_N"].append(float(total.max()))
                    r["settled_N"].append(float(total[-10:].mean()))
                    r["final_position"].append(float(fingers[-1].mean()))
                    r["chatter_N"].append(float(np.diff(total[-30:]).std()))
    print(f"{'material':16s} {'n':>5s} " + " ".join(f"{k:>17s}" for k in KEYS))
    for material in sorted(rows):
        r = rows[material]
        cells = " ".join(f"{np.mean(r[k]):8.2f} ±{np.std(r[k]):7.2f}" for k in KEYS)
        print(f"{material:16s} {len(r['peak_N']):5d} {cells}")


if __name__ == "__main__":
    main(sys.argv[1])
