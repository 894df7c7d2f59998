"""Simulated OptoForce fingertip sensors: pad contact forces, an even sample clock and a sensor model.

Per control tick (``physics.substeps`` physics steps, docs/sim-physics.md#control-ticks)
:class:`SimTactileSensors` sums, for each pad, the contact forces pybullet reports at the tick's last physics
step (normal plus both friction components, docs/sim-physics.md#fingertip-forces; it reads exactly 0 without
contact, unlike pybullet's F/T sensor) and rotates the sum into the pad frame (z along the pad's outward normal,
y along the finger towards the tip). The reported vector is the force the pad exerts on what it touches
(the reaction of the contact force on the pad), so Fz > 0 when the pad is pushed; a surface dragged
across the pad in +x reads Fx < 0.

Samples fall on an even clock, sample k at exactly ``k / rate_hz`` seconds: 240 Hz control ticks (the default) give
2 or 3 ticks per 10 ms, 120 Hz ones (2 sub-steps) 1 or 2, so each sample is interpolated linearly between the two
ticks that bracket it (several samples between two ticks when the rate is above the ticks', as the emulated DAQ's 1
kHz).
Then the sensor model (:class:`SimSensorsConfig`): a first-order low-pass at
``lowpass_hz``, a per-axis bias drawn once per connect (``bias_std``), white Gaussian noise
(``noise_std``), the tare offset, quantisation; F is the magnitude of (Fx, Fy, Fz) after the model.
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any

import numpy as np

from gws.hal.lifecycle import Lifecycle
from gws.hal.types import TactileSample
from gws.sim_backend.gripper_model import GripperBody
from gws.sim_backend.options import SimSensorsConfig
from gws.sim_backend.world import SimWorld

BUFFER_S = 60.0
"""Seconds of samples kept when nobody reads (the oldest are dropped)."""
TARE_SAMPLES = 10
"""``tare()`` averages this many of the newest samples (100 ms at 100 Hz: the noise left in the offset is
noise_std / sqrt(10))."""


def pad_forces_world(contacts: tuple, body_id: int, pad_index: dict[int, int]) -> list[list[float]] | None:
    """Contact force ON each pad in the world frame, [[fx, fy, fz] for A, B, C], from ``getContactPoints``
    rows with the gripper as body A; None when no pad touches anything."""
    out: list[list[float]] | None = None
    pad_of = pad_index.get
    for c in contacts:
        i = pad_of(c[3])
        if i is None or c[2] == body_id:
            continue
        if out is None:
            out = [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
        # the whole row at once, no slice: (flag, bodies, links, positions on A and B), normal on B, (distance),
        # normal force, the two friction forces and their directions
        _, _, _, _, _, _, _, (nx, ny, nz), _, fn, f1, (ax, ay, az), f2, (bx, by, bz) = c
        row = out[i]
        row[0] += fn * nx + f1 * ax + f2 * bx
        row[1] += fn * ny + f1 * ay + f2 * by
        row[2] += fn * nz + f1 * az + f2 * bz
    return out


def step_pad_forces(world: SimWorld, body_id: int, pad_index: dict[int, int]) -> list[list[float]] | None:
    """:func:`pad_forces_world` of this step's contacts of ``body_id``, summed once a step
    (:meth:`SimWorld.contact_summary`): the sensors and the wrist's force guard read the same step, and a hand
    closed on an object has some 36 rows. ``pad_index`` is the body's pad links (the same for every reader);
    the result is shared, not to be changed."""
    return world.contact_summary(body_id, "pad_forces", lambda pts: pad_forces_world(pts, body_id, pad_index))


def rotate_into(q: tuple[float, float, float, float], v: list[float]) -> tuple[float, float, float]:
    """``R(q)^T v``: world vector ``v`` in the frame whose orientation is the quaternion q (x, y, z, w)."""
    x, y, z, w = -q[0], -q[1], -q[2], q[3]  # the conjugate rotates world -> frame
    vx, vy, vz = v
    tx = 2.0 * (y * vz - z * vy)
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    return (vx + w * tx + (y * tz - z * ty), vy + w * ty + (z * tx - x * tz), vz + w * tz + (x * ty - y * tx))


_NO_FORCE = [0.0] * 9
"""The raw forces of a step in which no pad touches anything (one shared list: nobody changes a raw reading)."""

NOISE_BLOCK = 512
"""Noise is drawn in blocks of this many samples (fewer generator calls; same stream for a seed)."""


class SimTactileSensors(Lifecycle):
    """Three fingertip force sensors in pybullet, conforming to :class:`gws.hal.protocols.TactileSensors`.

    Deterministic given ``seed`` (or the ``rng`` passed in): the bias is drawn at each ``connect()``,
    the noise per sample, both from that generator. ``read()`` drains the samples taken since the last
    read, oldest first; ``latest()`` is the newest; ``tare()`` zeroes the current reading."""

    name = "sensors"

    def __init__(self, world: SimWorld, body: GripperBody, cfg: SimSensorsConfig | None = None, *,
                 seed: int = 0, rng: np.random.Generator | None = None, name: str | None = None) -> None:
        super().__init__(name)
        self.world = world
        self.body = body
        self.cfg = cfg or SimSensorsConfig()
        self._rng = rng if rng is not None else np.random.default_rng(seed)
        self._rate = float(self.cfg.rate_hz)
        self._bid = body.body_id
        self._pads = body.pad_links
        self._pad_index = {link: i for i, link in enumerate(self._pads)}
        self._get_link_state = world.client.getLinkState
        self._get_link_states = world.client.getLinkStates
        fc = float(self.cfg.lowpass_hz)
        self._alpha = 1.0 - math.exp(-2.0 * math.pi * fc / self._rate) if fc > 0 else 1.0
        self._noise_std = float(self.cfg.noise_std)
        self._quant = float(self.cfg.quantization)
        self._bias = [0.0] * 9
        self._offset = [0.0] * 9
        self._filt = [0.0] * 9
        self._prev_raw = [0.0] * 9
        self._noise: list[list[float]] = []
        self._noise_i = 0
        self._prev_t = 0.0
        self._next_k = 0
        self._buf: deque[TactileSample] = deque(maxlen=int(BUFFER_S * self._rate) + 1)
        self._latest: TactileSample | None = None
        self._recent: deque[TactileSample] = deque(maxlen=TARE_SAMPLES)
        self._registered = False

    # --- lifecycle ---------------------------------------------------------------------------------------
    def _on_connect(self) -> None:
        self._bias = (self._rng.normal(0.0, float(self.cfg.bias_std), 9).tolist() if self.cfg.bias_std > 0
                      else [0.0] * 9)
        self._offset = [0.0] * 9
        self._noise, self._noise_i = [], 0
        self._prev_raw = self._raw()
        self._filt = list(self._prev_raw)
        self._prev_t = self.world.time
        self._next_k = math.ceil(self._prev_t * self._rate - 1e-9)
        self._buf.clear()
        self._recent.clear()
        self._latest = None
        if not self._registered:
            self.world.add_post_step(self._on_step)
            self.world.register_state(self._snapshot, self._restore)
            self._registered = True

    def _on_disconnect(self) -> None:
        if self._registered and not self.world.closed:
            self.world.remove_callback(self._on_step)
            self._registered = False

    # --- the TactileSensors Protocol -------------------------------------------------------------------
    @property
    def rate_hz(self) -> float:
        return self._rate

    def read(self) -> list[TactileSample]:
        """The samples taken since the previous call, oldest first."""
        self.require_connected()
        out = list(self._buf)
        self._buf.clear()
        return out

    def latest(self) -> TactileSample:
        """The newest sample (a zero sample at the current time before the first one)."""
        self.require_connected()
        if self._latest is None:
            return TactileSample(self.world.time, np.zeros(12, dtype=np.float32))
        return self._latest

    def tare(self) -> None:
        """Takes the mean (Fx, Fy, Fz) of the newest ``TARE_SAMPLES`` samples as the new zero."""
        self.require_connected()
        recent = list(self._recent)
        if not recent:
            return
        xyz = np.mean([s.values.reshape(3, 4)[:, 1:].reshape(9) for s in recent], axis=0)
        self._offset = [o + float(x) for o, x in zip(self._offset, xyz, strict=True)]

    # --- raw forces ----------------------------------------------------------------------------------------
    def raw(self) -> np.ndarray:
        """The noiseless pad forces now, shape (9,) (A xyz, B xyz, C xyz) in the pad frames, sign as in the
        module docstring."""
        return np.asarray(self._raw())

    def _raw(self) -> list[float]:
        fw = step_pad_forces(self.world, self._bid, self._pad_index)
        if fw is None:
            return _NO_FORCE
        pushed = [i for i in range(3) if fw[i][0] != 0.0 or fw[i][1] != 0.0 or fw[i][2] != 0.0]
        if not pushed:
            return _NO_FORCE
        out = [0.0] * 9
        if len(pushed) == 1:  # one link: getLinkState is the cheaper call
            orns = [self._get_link_state(self._bid, self._pads[pushed[0]])[5]]
        else:  # several: one getLinkStates call (the same numbers as one getLinkState each)
            orns = [ls[5] for ls in self._get_link_states(self._bid, [self._pads[i] for i in pushed])]
        for i, orn in zip(pushed, orns, strict=True):
            fx, fy, fz = rotate_into(orn, fw[i])
            out[3 * i], out[3 * i + 1], out[3 * i + 2] = -fx, -fy, -fz
        return out

    def _on_step(self) -> None:
        t = self.world.time
        rate = self._rate
        k = self._next_k
        if k / rate > t + 1e-12:
            # no sample in this step: remember the raw value only if the next step brackets a sample
            if (k / rate) <= t + self.world.dt + 1e-12:
                self._prev_raw = self._raw()
            self._prev_t = t
            return
        cur = self._raw()
        t0, r0 = self._prev_t, self._prev_raw
        span = t - t0
        while k / rate <= t + 1e-12:
            s = k / rate
            w = (s - t0) / span if span > 0 else 1.0
            if r0 is _NO_FORCE and cur is _NO_FORCE:  # interpolates to exactly 0.0 (w >= 0)
                self._emit(s, _NO_FORCE)
            else:  # a + w * (b - a) per axis, written out
                a0, a1, a2, a3, a4, a5, a6, a7, a8 = r0
                b0, b1, b2, b3, b4, b5, b6, b7, b8 = cur
                self._emit(s, [a0 + w * (b0 - a0), a1 + w * (b1 - a1), a2 + w * (b2 - a2),
                               a3 + w * (b3 - a3), a4 + w * (b4 - a4), a5 + w * (b5 - a5),
                               a6 + w * (b6 - a6), a7 + w * (b7 - a7), a8 + w * (b8 - a8)])
            k += 1
        self._next_k = k
        self._prev_raw, self._prev_t = cur, t

    def reseed(self, rng: np.random.Generator) -> None:
        """Draw the noise from ``rng`` from now on (the bias stays): an episode's own stream, so that one
        episode of a run can be re-run alone with the same sensor noise."""
        self._rng = rng
        self._noise, self._noise_i = [], 0

    def _noise_row(self) -> list[float]:
        if self._noise_i >= len(self._noise):
            self._noise = (self._noise_std * self._rng.standard_normal((NOISE_BLOCK, 9))).tolist()
            self._noise_i = 0
        row = self._noise[self._noise_i]
        self._noise_i += 1
        return row

    def _emit(self, t: float, raw: list[float]) -> None:
        # the sensor model per axis, written out (it runs for every sample): f = filt + a * (raw - filt),
        # x = f + bias - offset (+ noise), quantised as round(x / q) * q; the same operations in the same
        # order as a loop over the nine axes, so the same numbers
        a = self._alpha
        filt = self._filt
        r0, r1, r2, r3, r4, r5, r6, r7, r8 = raw
        g0, g1, g2, g3, g4, g5, g6, g7, g8 = filt
        g0 += a * (r0 - g0)
        g1 += a * (r1 - g1)
        g2 += a * (r2 - g2)
        g3 += a * (r3 - g3)
        g4 += a * (r4 - g4)
        g5 += a * (r5 - g5)
        g6 += a * (r6 - g6)
        g7 += a * (r7 - g7)
        g8 += a * (r8 - g8)
        self._filt = [g0, g1, g2, g3, g4, g5, g6, g7, g8]
        b0, b1, b2, b3, b4, b5, b6, b7, b8 = self._bias
        o0, o1, o2, o3, o4, o5, o6, o7, o8 = self._offset
        ax, ay, az = g0 + b0 - o0, g1 + b1 - o1, g2 + b2 - o2
        bx, by, bz = g3 + b3 - o3, g4 + b4 - o4, g5 + b5 - o5
        cx, cy, cz = g6 + b6 - o6, g7 + b7 - o7, g8 + b8 - o8
        if self._noise_std > 0:
            n0, n1, n2, n3, n4, n5, n6, n7, n8 = self._noise_row()
            ax, ay, az, bx, by, bz, cx, cy, cz = (ax + n0, ay + n1, az + n2, bx + n3, by + n4, bz + n5,
                                                  cx + n6, cy + n7, cz + n8)
        q = self._quant
        if q > 0:
            ax, ay, az = round(ax / q) * q, round(ay / q) * q, round(az / q) * q
            bx, by, bz = round(bx / q) * q, round(by / q) * q, round(bz / q) * q
            cx, cy, cz = round(cx / q) * q, round(cy / q) * q, round(cz / q) * q
        sqrt = math.sqrt
        sample = TactileSample(t, np.array((sqrt(ax * ax + ay * ay + az * az), ax, ay, az,
                                            sqrt(bx * bx + by * by + bz * bz), bx, by, bz,
                                            sqrt(cx * cx + cy * cy + cz * cz), cx, cy, cz), dtype=np.float32))
        self._buf.append(sample)
        self._recent.append(sample)
        self._latest = sample

    # --- save / restore ------------------------------------------------------------------------------------
    def _snapshot(self) -> tuple:
        return (list(self._filt), list(self._prev_raw), self._prev_t, self._next_k, list(self._offset),
                self._latest)

    def _restore(self, snap: tuple) -> None:
        filt, prev_raw, prev_t, next_k, offset, latest = snap
        self._filt, self._prev_raw, self._prev_t = list(filt), list(prev_raw), prev_t
        self._next_k, self._offset, self._latest = next_k, list(offset), latest
        self._buf.clear()
        self._recent.clear()


# --- options and builder (``sensors: {type: sim}``) -------------------------------------------------------
def build_sensors(options: SimSensorsConfig, ctx: Any) -> SimTactileSensors:
    world = ctx.need_world("sensors", options)
    return SimTactileSensors(world, ctx.gripper_body, options, rng=np.random.default_rng(ctx.rng.integers(2**63)))
