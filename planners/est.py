"""Expansive Space Trees, ours: the EST of OMPL in numpy.

The pip wheel's ``ompl.geometric`` (2.0.1) has no EST, and a Python subclass of ``ompl.base.Planner`` is
called by ``solve()`` but crashes the process when it is garbage-collected (docs/sim-physics.md#ompl-bindings;
reproduced here: a segfault on the first ``gc.collect()``), which a long-running robot process and a test
suite cannot live with. :func:`est` is the EST of OMPL (Sucan's implementation: expand a node picked with
probability inversely proportional to its neighbourhood density, to a sample within ``range`` of it, goal
bias 0.05, neighbourhood radius range / 3) written in numpy; :class:`gws.planners.motion.MotionPlanner`
runs it over **the same OMPL SpaceInformation** as RRTConnect (state space, bounds, the
DiscreteMotionValidator at the same resolution, our validity checker), so that the RRTConnect/EST
comparison measures only the search strategy.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

EST_GOAL_BIAS = 0.05
"""OMPL EST's default goal bias."""


def est(check_motion: Callable[[np.ndarray, np.ndarray], bool], start: np.ndarray, goal: np.ndarray,
        lower: np.ndarray, upper: np.ndarray, range_: float, deadline: float, rng: np.random.Generator,
        goal_bias: float = EST_GOAL_BIAS) -> list[np.ndarray] | None:
    """Expansive Space Trees (OMPL's EST) from ``start`` until the goal joins the tree or the
    ``time.perf_counter()`` ``deadline`` passes; the path as a list of states, or None.

    Each iteration picks a tree node with probability proportional to 1 / (1 + its neighbours within
    ``range_ / 3``), samples the goal (probability ``goal_bias``) or a state uniformly within ``range_`` of
    the node in every coordinate (clipped to the bounds), pulls it back to distance ``range_``, and adds
    it when ``check_motion(node, state)`` holds. The goal counts as reached only when it is added."""
    dim = len(start)
    cap = 1024
    nodes = np.empty((cap, dim))
    parent = np.empty(cap, dtype=np.int64)
    count = np.zeros(cap)
    nodes[0], parent[0], n = start, -1, 1
    radius = range_ / 3.0
    while time.perf_counter() < deadline:
        weights = 1.0 / (1.0 + count[:n])
        cdf = np.cumsum(weights)
        i = min(int(np.searchsorted(cdf, rng.random() * cdf[-1], side="right")), n - 1)
        base = nodes[i]
        to_goal = rng.random() < goal_bias
        x = goal.copy() if to_goal else np.clip(base + rng.uniform(-range_, range_, dim), lower, upper)
        dist = float(np.linalg.norm(x - base))
        if dist > range_:
            x = base + (x - base) * (range_ / dist)
        if dist < 1e-12 or not check_motion(base, x):
            continue
        if n == cap:
            cap *= 2
            nodes = np.resize(nodes, (cap, dim))
            parent = np.resize(parent, cap)
            count = np.resize(count, cap)
        near = np.linalg.norm(nodes[:n] - x, axis=1) <= radius
        count[:n] += near
        nodes[n], parent[n], count[n] = x, i, float(near.sum())
        n += 1
        if np.linalg.norm(x - goal) < 1e-9:
            path, k = [], n - 1
            while k != -1:
                path.append(nodes[k].copy())
                k = int(parent[k])
            return path[::-1]
    return None
