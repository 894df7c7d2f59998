"""The three OptoForce fingertip sensors as a HAL :class:`~gws.hal.protocols.TactileSensors`.

Either three single-channel DAQs (one port per finger A, B, C: 16-byte frames) or one 4-channel DAQ (one
port, 34-byte frames, fingers on three of its channels). Per port a :class:`~gws.hal.optoforce.port.DaqPort`
runs a reader thread that waits for bytes with a timeout (``read_timeout_s``; it never blocks forever),
checks the frames in them (header, checksum, resynchronisation:
:class:`~gws.hal.optoforce.frames.StreamParser`), notes their arrival time on the HAL clock and buffers them;
``read()`` and ``latest()`` take whatever has arrived at that moment (they also read the port themselves, so
they see every frame even in simulation, where frames appear as the main thread steps the world), decode the
buffered frames in one batch and turn them into samples. A frame that is due by the HAL clock but still in
transit is waited for, for :data:`SETTLE_S` at most.

- **Time.** A frame's time comes from the DAQ's 1 kHz sample counter, mapped onto the HAL clock
  (:class:`~gws.hal.optoforce.timing.CounterClock`): samples are evenly spaced and never stamped after they
  arrived.
- **Newtons.** F = counts / sensitivity, per sensor and axis (counts/N from each sensor's sensitivity
  report; a negative value flips that axis into the HAL's fingertip frame, z out of the pad).
- **Alignment.** Three DAQs sample on their own clocks: each sample of finger A is combined with the frames
  of B and C nearest to it (:class:`~gws.hal.optoforce.timing.Aligner`).
- **Status word.** A DAQ or sensor error in :data:`ERROR_FRAMES` frames in a row raises
  :class:`~gws.hal.errors.DeviceFault` (``code`` = the status word) from ``read()``/``latest()``; such
  frames are dropped. An error about a 4-channel DAQ's unused channel is ignored. A brief overload does
  not raise (the saturated values are kept, :meth:`OptoForceSensors.overloads` reports them); one that
  lasts ``overload_timeout_s`` of HAL-clock time does (:class:`~gws.hal.errors.DeviceFault`: the pad is
  pressed beyond its range, so the sensor or the object is at risk and its readings mean nothing).
- **Timeouts.** No frame from a port for ``dead_timeout_s`` of HAL-clock time raises
  :class:`~gws.hal.errors.DeviceTimeout`; a port that fails (unplugged) raises
  :class:`~gws.hal.errors.DeviceConnectionError`, both naming the port and the finger.
- **Tare.** ``tare()`` is done on the host (the mean of the newest :data:`TARE_SAMPLES` samples becomes the
  zero), immediately and without a round trip; ``zero_on_connect`` also zeroes the DAQs themselves at
  ``connect()`` with the configuration frame (clear, 2 ms, set: two sets in a row would not re-tare).
"""

from __future__ import annotations

import logging
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gws.hal.errors import DeviceFault, DeviceTimeout, HalError
from gws.hal.lifecycle import Lifecycle
from gws.hal.optoforce.frames import (
    DAQ_ERROR_MASK,
    OVERLOAD_MASK,
    SENSOR_ERROR_MASK,
    SENSOR_MASK,
    SPEEDS,
    ZERO_CLEAR,
    ZERO_SET,
    ConfigReply,
    DaqConfig,
    Layout,
    SerialNumber,
    decode_status,
    serial_number_request,
)
from gws.hal.optoforce.options import SensorSettings, check_settings
from gws.hal.optoforce.port import POLL_S, Chunk, DaqPort
from gws.hal.optoforce.timing import Aligner
from gws.hal.optoforce.transport import DAQ_BAUDRATE, SerialLink
from gws.hal.protocols import Clock
from gws.hal.types import FINGERS, TactileSample
from gws.hal.wait import wait_until

log = logging.getLogger(__name__)

BUFFER_S = 60.0
"""Seconds of samples kept when nobody reads (the oldest are dropped)."""
TARE_SAMPLES = 10
ERROR_FRAMES = 3
"""Consecutive frames with a DAQ or sensor error that make a fault (a single one is dropped quietly)."""
REZERO_GAP_S = 0.003
"""Between clearing and setting the DAQ's zero (the DAQ needs 2 ms)."""
ANCHOR_FRAMES = 5
"""``connect()`` waits for this many frames per DAQ, so the clock offset has settled before samples count."""
SETTLE_S = 0.02
"""Longest wall-clock wait of ``read()``/``latest()`` for a frame that is due by the HAL clock but still in
transit (USB latency; a pty delivers asynchronously too). Normally the frame is there, or comes within a
millisecond or two."""


@dataclass
class _Stats:
    error_frames: int = 0
    overload_frames: int = 0
    error_run: list[int] = field(default_factory=list)


class OptoForceSensors(Lifecycle):
    """The fingertip sensors through OptoForce DAQs, conforming to :class:`gws.hal.protocols.TactileSensors`."""

    name = "sensors"

    def __init__(self, links: list[SerialLink], clock: Clock, settings: SensorSettings,
                 name: str | None = None) -> None:
        super().__init__(name)
        if len(links) not in (1, 3):
            raise ValueError(f"{len(links)} DAQ ports: expected 3 (one single-channel DAQ per finger) or 1 "
                             f"(a 4-channel DAQ)")
        self.settings = s = settings
        self.clock = clock
        for link in links:
            link.device = self.name
        if len(links) == 3:
            self.ports = [DaqPort(link, Layout.ONE_CHANNEL, (i,), (0,), clock, s.read_timeout_s)
                          for i, link in enumerate(links)]
        else:
            self.ports = [DaqPort(links[0], Layout.FOUR_CHANNELS, (0, 1, 2), tuple(c - 1 for c in s.channels), clock,
                                  s.read_timeout_s)]
        self._rate = SPEEDS.get(s.speed, 100.0)
        scale = 1.0 / np.asarray(s.sensitivity, dtype=np.float64)  # (3 fingers, 3 axes): N per count
        self._port_scale = [scale[list(p.fingers)][None, :, :] for p in self.ports]
        """Per port: N per count of its fingers, shape (1, fingers, 3)."""
        self._aligner = Aligner([p.fingers for p in self.ports], 1.0 / self._rate)
        self._buf: deque[TactileSample] = deque(maxlen=int(BUFFER_S * self._rate) + 1)
        self._recent: deque[np.ndarray] = deque(maxlen=TARE_SAMPLES)
        self._offset = np.zeros((3, 3))
        self._latest: TactileSample | None = None
        self._connected_at = 0.0
        self._stats = _Stats(error_run=[0] * len(self.ports))
        self._fault: DeviceFault | None = None
        self._overload = [(False, False, False)] * 3
        self._overloaded_since: list[float | None] = [None] * 3

    # --- lifecycle ---------------------------------------------------------------------------------------------
    def _on_connect(self) -> None:
        s = self.settings
        opened: list[DaqPort] = []
        try:
            for port in self.ports:
                port.open()
                opened.append(port)
            for port in self.ports:
                self._configure(port, ZERO_CLEAR)
            if s.zero_on_connect:
                self.clock.sleep(REZERO_GAP_S)
                for port in self.ports:
                    self._configure(port, ZERO_SET)
            self._wait_first_frames()
        except BaseException:
            for port in opened:
                port.close()
            raise
        self._reset_buffers()

    def _on_disconnect(self) -> None:
        for port in self.ports:
            port.close()

    def _configure(self, port: DaqPort, zero: int) -> None:
        s = self.settings
        cfg = DaqConfig(s.speed, s.filter, zero)
        port.send(cfg.encode())
        what = f"the configuration frame (speed {s.speed}, filter {s.filter}, zero {zero})"
        reply = port.wait_reply(ConfigReply, s.config_timeout_s, what, self.name)
        assert isinstance(reply, ConfigReply)
        if not reply.ok:
            raise DeviceFault(f"{port.label}: the DAQ rejected {what} with code {reply.code}", device=self.name,
                              code=reply.code)

    def _wait_first_frames(self) -> None:
        s = self.settings
        marks = {id(p): p.frames for p in self.ports}
        silent: list[DaqPort] = []

        def anchored() -> bool:
            for port in self.ports:
                port.sync()
                port.check(self.name)
            silent[:] = [p for p in self.ports if p.frames - marks[id(p)] < ANCHOR_FRAMES]
            return not silent

        try:
            wait_until(self.clock, anchored, s.config_timeout_s, what="the first data frames", device=self.name,
                       period=POLL_S)
        except DeviceTimeout:  # which ports stayed silent is known only now
            names = ", ".join(p.label for p in silent)
            raise DeviceTimeout(f"no data frames from {names} within {s.config_timeout_s:.2f} s after the "
                                f"configuration", device=self.name) from None

    def _reset_buffers(self) -> None:
        for port in self.ports:
            port.take()
        self._aligner.clear()
        self._buf.clear()
        self._recent.clear()
        self._offset = np.zeros((3, 3))
        self._latest = None
        self._fault = None
        self._stats = _Stats(error_run=[0] * len(self.ports))
        self._connected_at = self.clock.now()

    # --- the TactileSensors Protocol ---------------------------------------------------------------------------
    @property
    def rate_hz(self) -> float:
        return self._rate

    def read(self) -> list[TactileSample]:
        """The samples that arrived since the previous call, oldest first."""
        self.require_connected()
        self._collect()
        out = list(self._buf)
        self._buf.clear()
        return out

    def latest(self) -> TactileSample:
        """The newest sample (a zero sample at the current time before the first one)."""
        self.require_connected()
        self._collect()
        if self._latest is None:
            return TactileSample(self.clock.now(), np.zeros(12, dtype=np.float32))
        return self._latest

    def tare(self) -> None:
        """The mean (Fx, Fy, Fz) of the newest ``TARE_SAMPLES`` samples becomes the zero (host side)."""
        self.require_connected()
        self._collect()
        if self._recent:
            self._offset = np.mean(np.stack(list(self._recent)), axis=0)

    # --- beyond the Protocol -------------------------------------------------------------------------------------
    def overloads(self) -> list[tuple[bool, bool, bool]]:
        """Per finger A, B, C: the Fx, Fy, Fz overload flags of its newest frame."""
        return list(self._overload)

    def stats(self) -> dict[str, Any]:
        """Frame counts per port and parser statistics (for ``gws-check``)."""
        ports = {p.label: {"frames": p.frames, "bad_checksums": p.parser.stats.bad_checksums,
                           "skipped_bytes": p.parser.stats.skipped_bytes,
                           "clock_corrections": p.counter_clock.corrections} for p in self.ports}
        return {"ports": ports, "error_frames": self._stats.error_frames,
                "overload_frames": self._stats.overload_frames}

    def serial_numbers(self) -> dict[str, str]:
        """Asks every DAQ for its serial number."""
        self.require_connected()
        out = {}
        for port in self.ports:
            port.send(serial_number_request())
            reply = port.wait_reply(SerialNumber, self.settings.config_timeout_s, "the serial-number request",
                                    self.name)
            assert isinstance(reply, SerialNumber)
            out[port.label] = reply.text
        return out

    # --- internals ------------------------------------------------------------------------------------------------
    def _collect(self) -> None:
        """Takes every port's frames, checks errors and timeouts, and turns the frames into samples."""
        now = self.clock.now()
        for port in self.ports:
            port.sync()
        self._settle(now)
        for i, port in enumerate(self.ports):
            port.check(self.name)
            for chunk in port.take():
                good = self._screen(i, port, chunk)
                if good.any():
                    self._push(i, port, chunk.t[good], chunk.values[good])
            last = port.last_arrival if port.last_arrival is not None else self._connected_at
            quiet = now - max(last, self._connected_at)
            if quiet > self.settings.dead_timeout_s:
                raise DeviceTimeout(f"{port.label}: no data frame for {quiet:.2f} s (dead-sensor timeout "
                                    f"{self.settings.dead_timeout_s:.2f} s)", device=self.name)
        if self._fault is not None:
            raise self._fault
        self._emit(self._aligner.pop())

    def _settle(self, now: float) -> None:
        """Waits (wall clock, at most :data:`SETTLE_S`) for frames that are due by now but still in transit."""
        period = 1.0 / self._rate
        deadline = time.monotonic() + SETTLE_S
        while True:
            for port in self.ports:
                port.decode()  # what the reader threads took meanwhile
            late = [p for p in self.ports if p.overdue(now, period)]
            left = deadline - time.monotonic()
            if not late or left <= 0:
                return
            for port in late:
                try:
                    ready = port.link.wait_readable(min(left, POLL_S))
                except HalError as e:
                    port.fail(e)
                    continue
                if ready:
                    port.sync()

    def _screen(self, i: int, port: DaqPort, chunk: Chunk) -> np.ndarray:
        """Mask of the frames without errors; updates the fault and overload state."""
        status = chunk.status.astype(np.int64)
        sensor_err = (status & SENSOR_ERROR_MASK) != 0
        daq_err = (status & DAQ_ERROR_MASK) != 0
        if port.layout is Layout.FOUR_CHANNELS:
            sensor_err &= port.reports_used[status & SENSOR_MASK]
        err = daq_err | sensor_err
        n_err = int(err.sum())
        self._stats.error_frames += n_err
        run = self._stats.error_run[i]
        for k in range(len(err)) if n_err else ():
            run = run + 1 if err[k] else 0
            if run >= ERROR_FRAMES and self._fault is None:
                word = int(status[k])
                self._fault = DeviceFault(f"{port.label}: {decode_status(word).describe()} "
                                          f"(status word 0x{word:04X}, {run} frames in a row)",
                                          device=self.name, code=word)
        self._stats.error_run[i] = run if n_err else 0
        over = (status & OVERLOAD_MASK) != 0
        if over.any():
            self._stats.overload_frames += int(over.sum())
        if len(status):
            self._note_overload(port, int(status[-1]))
        return ~err

    def _note_overload(self, port: DaqPort, word: int) -> None:
        st = decode_status(word)
        flags = (st.overload[0], st.overload[1], st.overload[2])
        for finger, channel in zip(port.fingers, port.channels, strict=True):
            mine = port.layout is not Layout.FOUR_CHANNELS or st.sensor in (0, channel + 1)
            new = flags if mine else (False, False, False)
            if any(new) and not any(self._overload[finger]):
                log.warning("%s: finger %s overloaded (%s)", self.name, FINGERS[finger], st.describe())
            self._overload[finger] = new
            if not any(new):
                self._overloaded_since[finger] = None
                continue
            now = self.clock.now()
            since = self._overloaded_since[finger]
            if since is None:
                since = self._overloaded_since[finger] = now
            held = now - since
            if held >= self.settings.overload_timeout_s and self._fault is None:
                self._fault = DeviceFault(f"{port.label}: finger {FINGERS[finger]} overloaded for {held:.2f} s "
                                          f"(limit {self.settings.overload_timeout_s:g} s; {st.describe()}): the "
                                          "pad is pressed beyond its range", device=self.name, code=word)

    def _push(self, i: int, port: DaqPort, t: np.ndarray, values: np.ndarray) -> None:
        n = len(t)
        per_channel = values.reshape(n, port.layout.channels, 3)[:, list(port.channels), :]
        xyz = per_channel * self._port_scale[i]
        self._aligner.push(i, t, xyz)

    def _emit(self, rows: list[tuple[float, np.ndarray]]) -> None:
        """Samples from aligned (t, xyz (3, 3)) rows: tare offset, magnitude, float32."""
        if not rows:
            return
        raw = np.stack([r for _, r in rows])
        self._recent.extend(raw[-TARE_SAMPLES:])
        xyz = raw - self._offset
        vals = np.empty((len(rows), 3, 4), dtype=np.float32)
        vals[:, :, 1:] = xyz
        vals[:, :, 0] = np.sqrt((xyz * xyz).sum(axis=2))
        flat = vals.reshape(len(rows), 12)
        samples = [TactileSample(t, flat[i]) for i, (t, _) in enumerate(rows)]
        self._buf.extend(samples)
        self._latest = samples[-1]


# --- builder (hal.builders): the config's sensors type ---------------------------------------------------------
def make_sensors(ports: list[str], settings: SensorSettings, clock: Clock, baudrate: int = DAQ_BAUDRATE,
                 link_factory: Callable[[str, int], SerialLink] | None = None) -> OptoForceSensors:
    make = link_factory or (lambda port, baud: SerialLink(port, baud))
    return OptoForceSensors([make(p, baudrate) for p in ports], clock, settings)


def build(options: Any, ctx: Any) -> OptoForceSensors:
    """``sensors: {type: optoforce, ports: [...], sensitivity: [[...]] * 3, speed, filter, ...}``."""
    settings = SensorSettings.from_options(options)
    check_settings(list(options.ports), settings, getattr(ctx.config, "source", ""))
    return make_sensors(list(options.ports), settings, ctx.clock, int(options.baudrate))
