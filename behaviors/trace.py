"""The per-trial trace of the closed loop: what was grasped, adjusted, estimated and decided, and how it
ended. The grasp behaviours append one dict per trial to the blackboard's ``trace`` (keys ``trial``,
``grasp``, ``mode``, ``adjustment``, ``bins``, ``p``, ``decision``, ``lifted``, ``held``, ``refused``, ``final``;
with ``policy.regrasp: belief`` also ``belief_before``, ``belief_after``, ``outcome`` and ``choice``, which
the Grasp measurement leaf writes);
the live view, the log and the run record show it."""

from __future__ import annotations

from typing import Any

import numpy as np


def trace_line(entry: dict[str, Any]) -> str:
    """One trial of the trace as a line: the adjustment and its bins, p, the decision, the outcome."""
    parts = [f"trial {entry['trial']} {entry.get('mode', '')}".rstrip()]
    if entry.get("adjustment") is not None:
        dx, dy, dz, dth = entry["adjustment"]
        parts.append(f"adjust ({100 * dx:+.1f}, {100 * dy:+.1f}, {100 * dz:+.1f} cm, {np.degrees(dth):+.0f}°) "
                     f"bins {entry.get('bins')}")
    if entry.get("choice"):
        parts.append(str(entry["choice"]))
    after = entry.get("belief_after")
    if after is not None:
        before = entry.get("belief_before") or after
        (bx, by), (ax, ay) = before["xy"], after["xy"]
        yaw = "" if after.get("yaw") is None else f", yaw {np.degrees(after['yaw']):+.0f}°"
        parts.append(f"belief ({100 * bx:.1f}, {100 * by:.1f}) -> ({100 * ax:.1f}, {100 * ay:.1f}) cm "
                     f"± {100 * after['spread']:.1f}{yaw}")
    if entry.get("refused"):
        parts.append(f"{entry['refused']} refused by the arm")
    if entry.get("p") is not None:
        parts.append(f"p={entry['p']:.2f}")
    if entry.get("decision"):
        parts.append(str(entry["decision"]))
    if entry.get("held") is not None:
        parts.append("held" if entry["held"] else "dropped")
    return ", ".join(parts)
