"""An OptoForce DAQ emulator that writes the documented frames to a pty, with fault injection.

:class:`DaqEmulator` is the DAQ's protocol state, with no I/O: it samples at 1 kHz (the counter counts
these samples), low-pass filters at the configured cut-off (a first-order filter: the real DAQ's filter
type is not documented), converts newtons to counts with per-channel sensitivities, applies the zero
offset, and emits a frame every ``speed`` samples. It answers configuration frames (7-byte reply, X = 0
accepted, 1 bad checksum, 2 bad speed or filter) and serial-number requests, and it reproduces the
documented quirk that a second "zero" without a "clear" in between does not re-tare.

Fault injection (any thread): :meth:`DaqEmulator.corrupt` (bad checksums), :meth:`DaqEmulator.drop_bytes`
(a byte missing from frames), :meth:`DaqEmulator.garbage` (bytes between frames),
:meth:`DaqEmulator.set_status` (DAQ or sensor errors in the status word), :meth:`DaqEmulator.overload`,
and :meth:`PtyDaq.unplug`.

:class:`PtyDaq` puts one emulator on a :class:`~gws.hal.emulators.pty.RawPty`; :class:`StreamingDaq` adds a
thread that streams in real time from a force source. Standalone::

    python -m gws.hal.emulators.optoforce_pty --count 3 --link /tmp/gws-daq   # /tmp/gws-daq-a, -b, -c
    python -m gws.hal.emulators.optoforce_pty --channels 4 --link /tmp/gws-daq
"""

from __future__ import annotations

import argparse
import math
import sys
import threading
import time
from collections.abc import Callable

import numpy as np

from gws.hal.emulators import serve_until_stopped
from gws.hal.emulators.pty import RawPty
from gws.hal.optoforce.frames import (
    CONFIG_HEADER,
    CONFIG_SIZE,
    COUNTER_HZ,
    FILTER_HZ,
    SERIAL_REQUEST_HEADER,
    SERIAL_REQUEST_SIZE,
    SPEEDS,
    ZERO_CLEAR,
    ZERO_SET,
    ConfigReply,
    DaqConfig,
    Layout,
    SerialNumber,
    checksum_ok,
    encode_frame,
    encode_status,
)

POWER_ON = DaqConfig(speed=1, filter=4, zero=ZERO_CLEAR)
"""The configuration after power-up: 1 kHz, 15 Hz filter, no zero (it is not persistent)."""
INT16_MAX = 32767
OUT_BUFFER = 512
"""Bytes an emulator holds back while the pty is full; beyond that it drops whole frames, as a DAQ does when
the host does not read (a small FIFO, not seconds of old data)."""

ForceSource = Callable[[float], np.ndarray]
"""Newtons at time t: shape (channels, 3)."""


class DaqEmulator:
    """One DAQ with ``channels`` = 1 or 4 three-axis channels (module docstring)."""

    def __init__(self, channels: int = 1, sensitivity: np.ndarray | list | None = None, serial: str = "EMU00001",
                 missing_channels: tuple[int, ...] = ()) -> None:
        if channels not in (1, 4):
            raise ValueError(f"an OptoForce DAQ has 1 or 4 channels, not {channels}")
        self.layout = Layout.ONE_CHANNEL if channels == 1 else Layout.FOUR_CHANNELS
        self.channels = channels
        sens = np.full((channels, 3), 400.0) if sensitivity is None else np.asarray(sensitivity, dtype=np.float64)
        self.sensitivity = np.broadcast_to(sens, (channels, 3)).copy()
        self.serial = serial
        self.missing_channels = missing_channels
        """1-based channels reported as "sensor not detected" (an unused input of a 4-channel DAQ)."""
        self.config = POWER_ON
        self._lock = threading.Lock()
        self._rx = bytearray()
        self._filtered = np.zeros((channels, 3))
        self._offset = np.zeros((channels, 3))
        self._zeroed = False
        self._counter = 0
        self._frames = 0
        self._corrupt_every = 0
        self._drop_every = 0
        self._garbage = b""
        self._status_word = 0
        self._status_frames = 0
        self._overload: tuple[int, tuple[bool, bool, bool]] | None = None
        self.configs: list[DaqConfig] = []
        """Every configuration frame accepted, in order (for tests)."""

    # --- fault injection -------------------------------------------------------------------------------------
    def corrupt(self, every: int) -> None:
        """Every ``every``-th frame gets a wrong checksum (0: none)."""
        with self._lock:
            self._corrupt_every = max(0, every)

    def drop_bytes(self, every: int) -> None:
        """Every ``every``-th frame loses one byte in its middle (0: none)."""
        with self._lock:
            self._drop_every = max(0, every)

    def garbage(self, data: bytes) -> None:
        """``data`` goes out before the next frame."""
        with self._lock:
            self._garbage += data

    def set_status(self, word: int, frames: int | None = None) -> None:
        """The next ``frames`` frames (all, with None) carry this status word (0 clears it)."""
        with self._lock:
            self._status_word = word & 0xFFFF
            self._status_frames = -1 if frames is None else frames

    def overload(self, channel: int | None, axes: tuple[bool, bool, bool] = (True, False, False)) -> None:
        """Flags an overload on ``channel`` (1-based; None clears)."""
        with self._lock:
            self._overload = None if channel is None else (channel, axes)

    # --- the host's side ---------------------------------------------------------------------------------------
    def receive(self, data: bytes) -> bytes:
        """Bytes from the host; returns the replies to send back."""
        out = bytearray()
        with self._lock:
            rx = self._rx
            rx += data
            while rx:
                starts = [i for i in (rx.find(b"\xaa"), rx.find(b"\xab")) if i >= 0]
                if not starts:
                    rx.clear()
                    break
                del rx[:min(starts)]
                header, size = ((SERIAL_REQUEST_HEADER, SERIAL_REQUEST_SIZE) if rx[0] == 0xAB
                                else (CONFIG_HEADER, CONFIG_SIZE))
                k = min(4, len(rx))
                if rx[:k] != header[:k]:
                    del rx[:1]  # not a request: resynchronise
                    continue
                if len(rx) < size:
                    break  # the rest of the request is still on its way
                frame = bytes(rx[:size])
                del rx[:size]
                if header == CONFIG_HEADER:
                    out += self._configure(frame).encode()
                elif checksum_ok(frame):
                    out += SerialNumber(self.serial).encode()
        return bytes(out)

    def _configure(self, frame: bytes) -> ConfigReply:
        try:
            cfg = DaqConfig.decode(frame)
        except ValueError:
            return ConfigReply(1)
        if (cfg.speed != 0 and cfg.speed not in SPEEDS) or cfg.filter not in FILTER_HZ:
            return ConfigReply(2)
        if cfg.zero == ZERO_SET:
            if not self._zeroed:  # a second set without a clear in between is ignored, as on the DAQ
                self._offset = np.round(self._filtered * self.sensitivity)
                self._zeroed = True
        elif cfg.zero == ZERO_CLEAR:
            self._offset[:] = 0.0
            self._zeroed = False
        self.config = cfg
        self.configs.append(cfg)
        return ConfigReply(0)

    # --- sampling -------------------------------------------------------------------------------------------------
    def sample(self, forces: np.ndarray) -> bytes:
        """One internal 1 kHz sample of ``forces`` (N, shape (channels, 3)); returns a frame when one is due."""
        return self.sample_many(np.asarray(forces, dtype=np.float64).reshape(1, self.channels, 3))

    def sample_many(self, forces: np.ndarray) -> bytes:
        """Consecutive 1 kHz samples, shape (n, channels, 3) in N; returns the frames that fall due."""
        out = b""
        with self._lock:
            cfg = self.config
            fc = FILTER_HZ.get(cfg.filter, 0.0)
            alpha = 1.0 - math.exp(-2.0 * math.pi * fc / COUNTER_HZ) if fc > 0 else 1.0
            filtered = self._filtered
            for row in forces:
                filtered += alpha * (row - filtered)
                self._counter = (self._counter + 1) & 0xFFFF
                if cfg.speed and self._counter % cfg.speed == 0:
                    out += self._frame()
        return out

    def _frame(self) -> bytes:
        counts = np.round(self._filtered * self.sensitivity) - self._offset
        saturated = np.abs(counts) >= INT16_MAX
        values = np.clip(counts, -INT16_MAX, INT16_MAX).astype(np.int64)
        status = self._status()
        if saturated.any() and not status:
            ch = int(np.argmax(saturated.any(axis=1)))
            status = encode_status(overload=tuple(bool(v) for v in saturated[ch]), sensor=ch + 1 if self.channels > 1
                                   else 0)
        frame = bytearray(encode_frame(self.layout, self._counter, status, values.reshape(-1).tolist()))
        self._frames += 1
        if self._corrupt_every and self._frames % self._corrupt_every == 0:
            frame[-1] ^= 0x5A
        if self._drop_every and self._frames % self._drop_every == 0:
            del frame[len(frame) // 2]
        out = self._garbage + bytes(frame)
        self._garbage = b""
        return out

    def _status(self) -> int:
        if self._status_frames:
            if self._status_frames > 0:
                self._status_frames -= 1
            return self._status_word
        if self._overload is not None:
            ch, axes = self._overload
            return encode_status(overload=axes, sensor=ch if self.channels > 1 else 0)
        if self.missing_channels:
            return encode_status(sensor_error=1, sensor=self.missing_channels[0])
        return 0


class PtyDaq:
    """An emulator on a pty: :meth:`pump` answers the host; :meth:`emit` writes frames (never blocking)."""

    def __init__(self, emulator: DaqEmulator, link: str | None = None) -> None:
        self.emulator = emulator
        self.pty = RawPty(link)
        self._out = bytearray()
        self.dropped_bytes = 0
        self._io = threading.Lock()

    @property
    def port(self) -> str:
        """What the driver opens."""
        return self.pty.name

    def pump(self) -> None:
        """Handles what the host wrote (configuration, serial-number requests)."""
        data = self.pty.read()
        if data:
            reply = self.emulator.receive(data)
            if reply:
                self.emit(reply)

    def emit(self, data: bytes) -> None:
        if not data and not self._out:
            return
        with self._io:
            out = self._out
            out += data
            n = self.pty.write(bytes(out))
            del out[:n]
            if len(out) > OUT_BUFFER:
                frame = self.emulator.layout.size
                excess = len(out) - OUT_BUFFER
                excess += (-excess) % frame
                self.dropped_bytes += excess
                del out[:excess]

    def unplug(self) -> None:
        """As if the USB cable were pulled: the driver's next read fails."""
        self.pty.close()

    @property
    def unplugged(self) -> bool:
        return self.pty.closed

    def close(self) -> None:
        self.pty.close()


class StreamingDaq(PtyDaq):
    """A :class:`PtyDaq` streaming in real time (wall clock) from ``source(t)`` in its own thread.

    The thread wakes every ``tick_s``, answers the host, and takes every 1 kHz sample due since the last
    wake (so the rate and counter are exact even though a thread cannot wake every millisecond)."""

    def __init__(self, emulator: DaqEmulator, source: ForceSource | None = None, link: str | None = None,
                 tick_s: float = 0.002, clock: Callable[[], float] = time.monotonic) -> None:
        super().__init__(emulator, link)
        self.source = source or (lambda t: np.zeros((emulator.channels, 3)))
        self.tick_s = tick_s
        self._clock = clock
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"optoforce-emulator {self.port}", daemon=True)

    def start(self) -> StreamingDaq:
        self._thread.start()
        return self

    def _run(self) -> None:
        t0 = self._clock()
        done = 0
        while not self._stop.is_set() and not self.unplugged:
            self.pump()
            due = int((self._clock() - t0) * COUNTER_HZ)
            chunk = bytearray()
            while done < due:
                done += 1
                chunk += self.emulator.sample(self.source(t0 + done / COUNTER_HZ))
            if chunk:
                self.emit(bytes(chunk))
            self._stop.wait(self.tick_s)

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(1.0)
        super().close()


def noise_source(channels: int, std: float, rng: np.random.Generator | None = None,
                 offset: float = 0.0) -> ForceSource:
    """White Gaussian force noise (N) around ``offset`` on every axis."""
    gen = rng or np.random.default_rng(0)
    return lambda t: offset + std * gen.standard_normal((channels, 3))


def noise_daqs(channels: int, count: int, link: str | None, sensitivity: float, noise: float) -> list[StreamingDaq]:
    """``count`` started :class:`StreamingDaq` of white noise (``noise`` N) around zero force, serial numbers
    EMU00001, EMU00002 ...; with ``link``, their ptys are linked at ``link`` (one DAQ) or ``link``-a, -b ..."""
    daqs: list[StreamingDaq] = []
    for i in range(count):
        path = None if link is None else link if count == 1 else f"{link}-{'abcdefgh'[i]}"
        emu = DaqEmulator(channels, np.full((channels, 3), sensitivity), serial=f"EMU{i + 1:05d}")
        daqs.append(StreamingDaq(emu, noise_source(channels, noise, np.random.default_rng(i)), path).start())
    return daqs


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m gws.hal.emulators.optoforce_pty",
                                 description="OptoForce DAQ emulators on ptys (noise around zero force).")
    ap.add_argument("--channels", type=int, choices=(1, 4), default=1, help="1-channel (default) or 4-channel DAQs")
    ap.add_argument("--count", type=int, default=None, help="how many DAQs (default: 3 of 1 channel, 1 of 4)")
    ap.add_argument("--link", help="make symlinks PREFIX-a, -b, -c (or PREFIX for one DAQ) to the ptys")
    ap.add_argument("--sensitivity", type=float, default=400.0, help="counts per newton on every axis")
    ap.add_argument("--noise", type=float, default=0.5, help="N, white noise per axis at 1 kHz (default 0.5)")
    args = ap.parse_args(argv)
    count = args.count or (3 if args.channels == 1 else 1)
    daqs = noise_daqs(args.channels, count, args.link or None, args.sensitivity, args.noise)
    for d in daqs:
        print(f"optoforce DAQ emulator ({args.channels} channel{'s' if args.channels > 1 else ''}): {d.port} "
              f"(pty {d.pty.path})", flush=True)
    return serve_until_stopped(*(d.close for d in daqs))


if __name__ == "__main__":
    sys.exit(main())
