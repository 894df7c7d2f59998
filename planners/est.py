"""Expansive Space Trees, ours: OMPL's EST and a bidirectional EST (as OMPL's BiEST) in numpy.

The pip wheel's ``ompl.geometric`` (2.0.1) has no EST, and a Python subclass of ``ompl.base.Planner`` is
called by ``solve()`` but crashes the process when it is garbage-collected (docs/sim-physics.md#ompl-bindings;
reproduced here: a segfault on the first ``gc.collect()``), which a long-running robot process and a test
suite cannot live with. So both are written here and :class:`gws.planners.motion.MotionPlanner` runs them
over **the same OMPL SpaceInformation** as RRTConnect (state space, bounds, the DiscreteMotionValidator at
the same resolution, our validity checker), so that a comparison with RRTConnect measures only the search
strategy.

- :func:`est`: the EST of OMPL (Sucan's implementation): expand a node picked with probability inversely
  proportional to its neighbourhood density, to a sample within ``range`` of it, goal bias 0.05,
  neighbourhood radius range / 3. The goal is reached only when a goal-biased sample lands on it.
- :func:`biest`, the default (``PlannerSettings.est_trees = 2``): the same expansion from both the start
  and the goal, the trees in turn, and every new node tries to join the *other* tree's nearest node
  (within ``connect`` ranges) with one motion check, as OMPL's BiEST (which tries only the neighbours within
  range / 3). One tree found the goal only by chance (1 in 20 samples, and then only when the straight
  motion to it is free); two trees that try to meet after every expansion need a tenth of the checks.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

EST_GOAL_BIAS = 0.05
"""OMPL EST's default goal bias."""
BIEST_CONNECT = 3.0
"""Ranges within which a new node of one tree tries the other tree's nearest node."""

MotionCheck = Callable[[np.ndarray, np.ndarray], bool]


class _Tree:
    """Nodes, their parents and their neighbour counts (within ``radius``), grown by doubling."""

    def __init__(self, root: np.ndarray, radius: float) -> None:
        self.nodes = np.empty((256, len(root)))
        self.parent = np.empty(256, dtype=np.int64)
        self.count = np.zeros(256)
        self.nodes[0], self.parent[0], self.n, self.radius = root, -1, 1, radius

    def pick(self, rng: np.random.Generator) -> int:
        """A node drawn with probability proportional to 1 / (1 + its neighbours)."""
        cdf = np.cumsum(1.0 / (1.0 + self.count[: self.n]))
        return min(int(np.searchsorted(cdf, rng.random() * cdf[-1], side="right")), self.n - 1)

    def add(self, x: np.ndarray, parent: int) -> int:
        n = self.n
        if n == len(self.nodes):
            self.nodes = np.resize(self.nodes, (2 * n, self.nodes.shape[1]))
            self.parent = np.resize(self.parent, 2 * n)
            self.count = np.resize(self.count, 2 * n)
        near = np.linalg.norm(self.nodes[:n] - x, axis=1) <= self.radius
        self.count[:n] += near
        self.nodes[n], self.parent[n], self.count[n] = x, parent, float(near.sum())
        self.n = n + 1
        return n

    def branch(self, k: int) -> list[np.ndarray]:
        """The states from node ``k`` back to the root."""
        out = []
        while k != -1:
            out.append(self.nodes[k].copy())
            k = int(self.parent[k])
        return out


def _near(base: np.ndarray, lower: np.ndarray, upper: np.ndarray, range_: float,
          rng: np.random.Generator) -> np.ndarray:
    """A state uniform within ``range_`` of ``base`` in every coordinate (clipped to the bounds), pulled
    back to distance ``range_`` (OMPL's sampleUniformNear, then EST's range)."""
    x = np.clip(base + rng.uniform(-range_, range_, len(base)), lower, upper)
    dist = float(np.linalg.norm(x - base))
    return base + (x - base) * (range_ / dist) if dist > range_ else x


def est(check_motion: MotionCheck, start: np.ndarray, goal: np.ndarray,
        lower: np.ndarray, upper: np.ndarray, range_: float, deadline: float, rng: np.random.Generator,
        goal_bias: float = EST_GOAL_BIAS) -> list[np.ndarray] | None:
    """Expansive Space Trees (OMPL's EST) from ``start`` until the goal joins the tree or the
    ``time.perf_counter()`` ``deadline`` passes; the path as a list of states, or None.

    Each iteration picks a tree node with probability proportional to 1 / (1 + its neighbours within
    ``range_ / 3``), samples the goal (probability ``goal_bias``) or a state uniformly within ``range_`` of
    the node in every coordinate (clipped to the bounds), pulls it back to distance ``range_``, and adds
    it when ``check_motion(node, state)`` holds. The goal counts as reached only when it is added."""
    tree = _Tree(start, range_ / 3.0)
    while time.perf_counter() < deadline:
        i = tree.pick(rng)
        base = tree.nodes[i]
        to_goal = rng.random() < goal_bias
        if to_goal:
            x = goal.copy()
            dist = float(np.linalg.norm(x - base))
            if dist > range_:
                x = base + (x - base) * (range_ / dist)
        else:
            x = _near(base, lower, upper, range_, rng)
        if float(np.linalg.norm(x - base)) < 1e-12 or not check_motion(base, x):
            continue
        k = tree.add(x, i)
        if np.linalg.norm(x - goal) < 1e-9:
            return tree.branch(k)[::-1]
    return None


def biest(check_motion: MotionCheck, start: np.ndarray, goal: np.ndarray,
          lower: np.ndarray, upper: np.ndarray, range_: float, deadline: float, rng: np.random.Generator,
          connect: float = BIEST_CONNECT) -> list[np.ndarray] | None:
    """Bidirectional Expansive Space Trees from ``start`` and ``goal`` until they join or the
    ``time.perf_counter()`` ``deadline`` passes; the path start to goal as a list of states, or None.

    First the straight motion start-goal. Then the trees take turns: one expands as in :func:`est` (a node
    by inverse density, a sample within ``range_`` of it, kept when the motion to it is free, no goal
    bias), and a kept node tries to join the other tree's nearest node when that is within
    ``connect * range_``. Deterministic for a given ``rng`` state (until the deadline)."""
    if check_motion(start, goal):
        return [start.copy(), goal.copy()]
    trees = (_Tree(start, range_ / 3.0), _Tree(goal, range_ / 3.0))
    side = 0
    while time.perf_counter() < deadline:
        grow, other = trees[side], trees[1 - side]
        i = grow.pick(rng)
        base = grow.nodes[i]
        x = _near(base, lower, upper, range_, rng)
        if float(np.linalg.norm(x - base)) >= 1e-12 and check_motion(base, x):
            k = grow.add(x, i)
            d = np.linalg.norm(other.nodes[: other.n] - x, axis=1)
            m = int(np.argmin(d))
            if d[m] <= connect * range_ and check_motion(x, other.nodes[m]):
                path = grow.branch(k)[::-1] + other.branch(m)
                return path if side == 0 else path[::-1]
        side = 1 - side
    return None
