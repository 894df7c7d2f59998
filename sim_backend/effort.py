"""The simulated arm's own contact sense: an effort-based estimate of the external force on the hand, as the
real Fetch has it, and the guard that stops a guarded move on it.

The real Fetch has no wrist force sensor. Its guarded moves (:mod:`gws.hal.fetch.rosbridge`, ``_guard``) read the
joint efforts of ``/joint_states`` (about 100 Hz), estimate the force at the tool from their change since the
goal's start through the tool Jacobian, ``F = pinv(J^T) (tau - tau_0)``, and cancel the goal when ``|F|``
passes ``max(limit, min_force_limit)``: a floor of 15 N, because the efforts are noisy (motor currents, gear
friction, the arm's own dynamics). :class:`EffortMonitor` is that estimate in simulation:

- what it estimates: the total external force on the gripper body, a 3-vector in the world frame, the sum over
  every contact row of the gripper (object, table, walls; the pads, the phalanges and the palm alike) of the
  normal force and both friction components (the same sum the fingertip sensors make per pad,
  docs/sim-physics.md#fingertip-forces) -- the wrist's view of the world; the hand's own weight and the arm's
  dynamics cancel in the change from the start;
- when: samples on an even clock at ``rate_hz`` (sample k at ``k / rate_hz`` s, taken at the first control tick at
  or after it), each usable ``latency_s`` later (the joint-state stream, the guard, the cancel and the controller's
  stop, together);
- how well: white Gaussian noise of ``noise_std`` N per axis on every sample, the baseline (the first sample of the
  move) included, drawn from the arm's own generator (deterministic per seed);
- the stop: ``|F - F_0| > max(limit, min_force_limit)`` on a sample as it becomes usable.

The simulated arms (:mod:`gws.sim_backend.wrist`, :mod:`gws.sim_backend.fetch_arm`) stop their guarded moves on
this estimate alone; the fingertip sensors are read separately through the HAL (the probe skill stops on them
itself). The exact forces are simulator truth: :func:`static_normal_force` is for labels and evaluation only.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from gws.hal.limits import floored_limit
from gws.sim_backend.world import SimWorld

NOISE_BLOCK = 512
"""Noise is drawn in blocks of this many samples (fewer generator calls; the same stream for a seed)."""


def external_force(contacts: tuple, body_id: int) -> tuple[float, float, float]:
    """The total contact force ON body ``body_id`` (world frame, N) from its ``getContactPoints(bodyA=...)`` rows:
    normal plus both friction components of every row with another body."""
    fx = fy = fz = 0.0
    for c in contacts:
        if c[2] == body_id:
            continue
        _, _, _, _, _, _, _, (nx, ny, nz), _, fn, f1, (ax, ay, az), f2, (bx, by, bz) = c
        fx += fn * nx + f1 * ax + f2 * bx
        fy += fn * ny + f1 * ay + f2 * by
        fz += fn * nz + f1 * az + f2 * bz
    return (fx, fy, fz)


def static_normal_force(world: SimWorld, body_id: int) -> float:
    """Simulator truth, for labels and evaluation only: the total normal force (N) of the table and the walls on
    ``body_id`` at the current physics step."""
    statics = world.static_bodies
    total = 0.0
    for c in world.contacts(body_id):
        if c[2] in statics:
            total += c[9]
    return total


class EffortMonitor:
    """The effort-based estimate of the external force on the hand and its guard (see the module docstring).

    ``start(limit)`` begins a guarded move, ``tick()`` (once per control tick, before the physics: it reads the last
    tick's contacts) returns True when the guard trips, ``end()`` ends the move. ``rng`` draws the noise."""

    def __init__(self, world: SimWorld, body_id: int, *, noise_std: float, rate_hz: float, latency_s: float,
                 min_force_limit: float, rng: np.random.Generator | None = None) -> None:
        self.world, self.body_id = world, body_id
        self.noise_std, self.rate_hz = float(noise_std), float(rate_hz)
        self.latency_s, self.min_force_limit = float(latency_s), float(min_force_limit)
        self._rng = rng if rng is not None else np.random.default_rng(0)
        self._noise: list[list[float]] = []
        self._noise_i = 0
        self.active = False
        self.limit = 0.0
        """The threshold of the running move: ``max(limit, min_force_limit)``."""
        self._next_k = 0
        self._pending: deque[tuple[float, tuple[float, float, float]]] = deque()
        self.baseline: tuple[float, float, float] | None = None
        self.last_estimate = 0.0
        """|F - F_0| of the newest usable sample of the running move (N; 0 before its baseline)."""

    def reseed(self, rng: np.random.Generator) -> None:
        """Draws the noise from ``rng`` from now on (an episode's own stream)."""
        self._rng = rng
        self._noise, self._noise_i = [], 0

    def start(self, limit: float) -> None:
        """A guarded move begins: its threshold ``max(limit, min_force_limit)``, a new baseline."""
        self.active = True
        self.limit = floored_limit(limit, self.min_force_limit)
        self._next_k = math.ceil(self.world.time * self.rate_hz - 1e-9)
        self._pending.clear()
        self.baseline = None
        self.last_estimate = 0.0

    def end(self) -> None:
        self.active = False
        self._pending.clear()

    def tick(self) -> bool:
        """Takes the sample that is due (if any), and checks those that have become usable; True = stop."""
        if not self.active:
            return False
        t = self.world.time
        rate = self.rate_hz
        if self._next_k / rate <= t + 1e-12:
            fx, fy, fz = external_force(self.world.contacts(self.body_id), self.body_id)
            if self.noise_std > 0:
                n0, n1, n2 = self._noise_row()
                fx, fy, fz = fx + n0, fy + n1, fz + n2
            self._pending.append((t + self.latency_s, (fx, fy, fz)))
            self._next_k = math.floor(t * rate + 1e-9) + 1
        pending = self._pending
        while pending and pending[0][0] <= t + 1e-12:
            f = pending.popleft()[1]
            b = self.baseline
            if b is None:
                self.baseline = f
                continue
            dx, dy, dz = f[0] - b[0], f[1] - b[1], f[2] - b[2]
            est = math.sqrt(dx * dx + dy * dy + dz * dz)
            self.last_estimate = est
            if est > self.limit:
                return True
        return False

    def _noise_row(self) -> list[float]:
        if self._noise_i >= len(self._noise):
            self._noise = (self.noise_std * self._rng.standard_normal((NOISE_BLOCK, 3))).tolist()
            self._noise_i = 0
        row = self._noise[self._noise_i]
        self._noise_i += 1
        return row

    def snapshot(self) -> tuple:
        return (self.active, self.limit, self._next_k, tuple(self._pending), self.baseline, self.last_estimate)

    def restore(self, snap: tuple) -> None:
        self.active, self.limit, self._next_k, pending, self.baseline, self.last_estimate = snap
        self._pending = deque(pending)
