"""Joint trajectories of the arm and their timing.

:func:`time_parameterize`: a piecewise-linear joint path to a trajectory within per-joint velocity and
acceleration limits (a forward/backward pass on the path speed, corner speeds bounded by the direction
change, then verified by finite differences and stretched if needed).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class JointTrajectory:
    """Joint positions (N, 7) at ``times`` (N,) from 0, and the velocities there (N, 7); at rest at both
    ends. Between points the positions are interpolated linearly in time."""

    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray

    @property
    def duration(self) -> float:
        return float(self.times[-1])

    @property
    def end(self) -> np.ndarray:
        return self.positions[-1]

    def sample(self, t: float) -> np.ndarray:
        """Positions at time ``t`` (clamped to the trajectory)."""
        times = self.times
        if t <= 0.0:
            return self.positions[0].copy()
        if t >= times[-1]:
            return self.positions[-1].copy()
        i = int(np.searchsorted(times, t, side="right")) - 1
        a = (t - times[i]) / (times[i + 1] - times[i])
        return self.positions[i] + a * (self.positions[i + 1] - self.positions[i])

    def segment_velocity(self, t: float) -> np.ndarray:
        """The mean velocity of the interval that contains ``t`` (zero outside the trajectory)."""
        times = self.times
        if t <= 0.0 or t >= times[-1]:
            return np.zeros(self.positions.shape[1])
        i = int(np.searchsorted(times, t, side="right")) - 1
        return (self.positions[i + 1] - self.positions[i]) / (times[i + 1] - times[i])

    def limit_ratios(self, max_velocity: np.ndarray, max_acceleration: np.ndarray) -> tuple[float, float]:
        """(largest |velocity| / limit, largest |acceleration| / limit) over joints, by finite differences:
        interval mean velocities, and their changes (from and to rest at the ends) over the mean of the
        two intervals' durations."""
        dt = np.diff(self.times)
        w = np.diff(self.positions, axis=0) / dt[:, None]
        zero = np.zeros((1, w.shape[1]))
        wz = np.vstack([zero, w, zero])
        dtz = np.concatenate([[0.0], dt, [0.0]])
        acc = np.diff(wz, axis=0) / ((dtz[:-1] + dtz[1:]) / 2)[:, None]
        return float(np.max(np.abs(w) / max_velocity)), float(np.max(np.abs(acc) / max_acceleration))

    def then(self, other: JointTrajectory) -> JointTrajectory:
        """This trajectory followed by ``other`` (which must start where this one ends)."""
        return JointTrajectory(np.concatenate([self.times, other.times[1:] + self.duration]),
                               np.vstack([self.positions, other.positions[1:]]),
                               np.vstack([self.velocities, other.velocities[1:]]))


def densify(path: np.ndarray, max_step: float) -> np.ndarray:
    """The path with points inserted so that no joint moves more than ``max_step`` between two points
    (at least two intervals in all); repeated points are dropped."""
    path = np.asarray(path, dtype=np.float64)
    keep = [path[0]]
    for q in path[1:]:
        if np.max(np.abs(q - keep[-1])) > 1e-9:
            keep.append(q)
    if len(keep) == 1:
        return np.vstack([keep[0], keep[0]])
    out = [keep[0]]
    for a, b in zip(keep, keep[1:], strict=False):
        n = max(1, int(math.ceil(np.max(np.abs(b - a)) / max_step)))
        if len(keep) == 2:
            n = max(n, 2)
        out += [a + (b - a) * (k / n) for k in range(1, n + 1)]
    return np.asarray(out)


def time_parameterize(path: np.ndarray, max_velocity: np.ndarray, max_acceleration: np.ndarray, *,
                      max_step: float = 0.05, segment_speed: np.ndarray | None = None) -> JointTrajectory:
    """A rest-to-rest trajectory along the piecewise-linear joint ``path`` within the limits.

    The path is densified (``max_step`` rad); the path speed (joint-space arc length per second) gets at
    each point the most that the velocity limits of both neighbouring intervals, ``segment_speed`` (per
    interval of the *densified* path when given, e.g. from a Cartesian speed) and the direction change
    there (``v^2 |du| / ds <= a/2``) allow; a forward and a backward pass then bound its change along the
    path by half the acceleration limits. Finally the finite-difference velocities and accelerations of
    :meth:`JointTrajectory.limit_ratios` are checked and, if any still exceeds its limit, every interval
    is stretched by the same factor (velocity scales by 1/c, acceleration by 1/c^2)."""
    if segment_speed is None:
        q = densify(path, max_step)
    else:
        q = np.asarray(path, dtype=np.float64)
        if len(q) == 2:  # one interval cannot start and end at rest: split it
            q = np.vstack([q[0], (q[0] + q[1]) / 2, q[1]])
            segment_speed = np.repeat(np.asarray(segment_speed, dtype=np.float64), 2)
    vmax, amax = np.asarray(max_velocity, dtype=np.float64), np.asarray(max_acceleration, dtype=np.float64)
    d = np.diff(q, axis=0)
    length = np.linalg.norm(d, axis=1)
    if np.any(length <= 0):
        raise ValueError("time_parameterize: repeated points in the path")
    u = d / length[:, None]
    au = np.abs(u)
    with np.errstate(divide="ignore"):
        seg_v = np.min(np.where(au > 1e-12, vmax / au, np.inf), axis=1)
        seg_a = 0.5 * np.min(np.where(au > 1e-12, amax / au, np.inf), axis=1)
    if segment_speed is not None:
        seg_v = np.minimum(seg_v, segment_speed)
    n = len(q)
    cap = np.empty(n)
    cap[0] = cap[-1] = 0.0
    cap[1:-1] = np.minimum(seg_v[:-1], seg_v[1:])
    if n > 2:
        du = np.abs(u[1:] - u[:-1])
        ds = (length[:-1] + length[1:]) / 2
        with np.errstate(divide="ignore"):
            corner = np.min(np.where(du > 1e-12, np.sqrt(0.5 * amax * ds[:, None] / du), np.inf), axis=1)
        cap[1:-1] = np.minimum(cap[1:-1], corner)
    v = cap.copy()
    for i in range(1, n):  # forward: accelerate at most seg_a
        v[i] = min(v[i], math.sqrt(v[i - 1] ** 2 + 2 * seg_a[i - 1] * length[i - 1]))
    for i in range(n - 2, -1, -1):  # backward: decelerate at most seg_a
        v[i] = min(v[i], math.sqrt(v[i + 1] ** 2 + 2 * seg_a[i] * length[i]))
    dt = 2 * length / (v[:-1] + v[1:])
    times = np.concatenate([[0.0], np.cumsum(dt)])
    traj = _with_velocities(times, q)
    rv, ra = traj.limit_ratios(vmax, amax)
    stretch = max(1.0, rv, math.sqrt(ra)) * (1.0 + 1e-9)
    if stretch > 1.0 + 1e-9:
        traj = _with_velocities(times * stretch, q)
    return traj


def _with_velocities(times: np.ndarray, q: np.ndarray) -> JointTrajectory:
    w = np.diff(q, axis=0) / np.diff(times)[:, None]
    vel = np.zeros_like(q)
    vel[1:-1] = (w[:-1] + w[1:]) / 2
    return JointTrajectory(times, q, vel)
