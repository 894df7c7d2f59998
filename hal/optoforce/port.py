"""One OptoForce DAQ's serial port as a stream of timestamped frames: :class:`DaqPort`.

A reader thread per port waits for bytes with a timeout (``read_timeout_s``; it never blocks forever), checks
the frames in them (header, checksum, resynchronisation: :class:`~gws.hal.optoforce.frames.StreamParser`),
notes their arrival time on the HAL clock and buffers them (:meth:`DaqPort.pump`, only the cheap part, per USB
packet). The caller's thread decodes what was buffered in one batch and stamps it
(:meth:`DaqPort.decode`, :class:`~gws.hal.optoforce.timing.CounterClock`); it may also read the port itself
(:meth:`DaqPort.sync`), so it sees every frame even in simulation, where frames appear as the main thread
steps the world. A failure of the link is kept and raised by :meth:`DaqPort.check`, naming the port and its
fingers; :meth:`DaqPort.open` after a failure starts afresh (parser, clock, undecoded frames, thread).
"""

from __future__ import annotations

import threading
from collections import deque
from dataclasses import dataclass

import numpy as np

from gws.hal.errors import DeviceConnectionError, HalError
from gws.hal.optoforce.frames import SENSOR_MASK, Layout, Reply, StreamParser
from gws.hal.optoforce.timing import CounterClock
from gws.hal.optoforce.transport import SerialLink
from gws.hal.protocols import Clock
from gws.hal.types import FINGERS
from gws.hal.wait import wait_until

POLL_S = 0.002
"""Period of the polls while waiting for a reply during ``connect()`` (HAL clock)."""


@dataclass
class Chunk:
    """One batch of a port's frames, decoded: HAL-clock stamps ``t`` (n,), and ``values`` and ``status`` as in
    :class:`~gws.hal.optoforce.frames.Frames`."""

    t: np.ndarray
    values: np.ndarray
    status: np.ndarray


class DaqPort:
    """One DAQ: its serial link, parser, reader thread and clock mapping. ``fingers[i]`` is fed by frame
    channel ``channels[i]`` (0-based)."""

    def __init__(self, link: SerialLink, layout: Layout, fingers: tuple[int, ...], channels: tuple[int, ...],
                 clock: Clock, read_timeout: float) -> None:
        self.link = link
        self.layout = layout
        self.fingers = fingers
        self.channels = channels
        self.clock = clock
        self.read_timeout = read_timeout
        self.parser = StreamParser(layout)
        self.reports_used = np.zeros(SENSOR_MASK + 1, dtype=bool)
        """Indexed by a status word's sensor field: 0 (no sensor named) or one of ``channels`` (1-based)."""
        self.reports_used[[0, *(c + 1 for c in channels)]] = True
        self.counter_clock = CounterClock()
        self._lock = threading.Lock()
        self._raw: list[tuple[float, bytes]] = []
        """(arrival, validated frame bytes) appended by :meth:`pump`, decoded by :meth:`decode`."""
        self._chunks: list[Chunk] = []
        self._replies: deque[Reply] = deque(maxlen=16)
        self.error: HalError | None = None
        self.last_arrival: float | None = None
        self.newest: float | None = None
        """HAL-clock stamp of the newest frame."""
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    @property
    def frames(self) -> int:
        """Valid data frames received since the port was made (the parser's count)."""
        return self.parser.stats.frames

    @property
    def label(self) -> str:
        names = "/".join(FINGERS[f] for f in self.fingers)
        return f"{self.link.port} (finger {names})"

    def open(self) -> None:
        self.link.open()
        self.link.reset_input()
        self.parser.reset()
        self.counter_clock.reset()
        self.error = None
        self.newest = None
        self._raw.clear()
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name=f"optoforce {self.link.port}", daemon=True)
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(4 * self.read_timeout + 0.5)
            self._thread = None
        self.link.close()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                if self.link.wait_readable(self.read_timeout):
                    self.pump()
            except HalError as e:
                self.fail(e)
                return

    def pump(self) -> None:
        """Takes what has arrived, checks its frames and notes the arrival time (reader thread or caller).

        Only the cheap part runs here, per USB packet; :meth:`decode` turns the frames into numbers."""
        with self._lock:
            if self.error is not None or not self.link.is_open:
                return
            data = self.link.read_available()
            if not data:
                return
            now = self.clock.now()
            runs, replies = self.parser.feed_runs(data)
            if runs:
                raw = runs[0] if len(runs) == 1 else b"".join(runs)
                self._raw.append((now, raw))
                self.last_arrival = now
            self._replies.extend(replies)

    def decode(self) -> None:
        """Decodes and timestamps the frames :meth:`pump` kept, in one batch (caller's thread)."""
        with self._lock:
            raw, self._raw = self._raw, []
            if not raw:
                return
            size = self.layout.size
            frames = self.parser.decode([r for _, r in raw])
            arrival = np.repeat([a for a, _ in raw], [len(r) // size for _, r in raw])
            t = self.counter_clock.stamp(frames.counter, arrival)
            self._chunks.append(Chunk(t, frames.values, frames.status))
            self.newest = float(t[-1])

    def sync(self) -> None:
        """:meth:`pump` then :meth:`decode` from the caller's thread, keeping a failure for :meth:`check`."""
        try:
            self.pump()
        except HalError as e:
            self.fail(e)
        self.decode()

    def fail(self, error: HalError) -> None:
        with self._lock:
            self.error = self.error or error

    def overdue(self, now: float, period: float) -> bool:
        """The next frame's stamp has passed on the HAL clock, but the frame is not here (yet)."""
        return self.error is None and self.newest is not None and self.newest + period <= now + 1e-9

    def take(self) -> list[Chunk]:
        with self._lock:
            out, self._chunks = self._chunks, []
            return out

    def take_reply(self, kind: type) -> Reply | None:
        with self._lock:
            for r in list(self._replies):
                if isinstance(r, kind):
                    self._replies.remove(r)
                    return r
        return None

    def send(self, data: bytes) -> None:
        self.link.write(data)

    def wait_reply(self, kind: type, timeout: float, what: str, device: str) -> Reply:
        """Polls (on the HAL clock) for a reply of ``kind``; raises :class:`DeviceTimeout` after ``timeout``."""
        got: list[Reply] = []

        def replied() -> bool:
            self.sync()
            self.check(device)
            reply = self.take_reply(kind)
            if reply is not None:
                got.append(reply)
            return bool(got)

        message = _literal(f"{self.label}: no reply to {what} within ") + "{timeout}" + \
            _literal(f" (is it an OptoForce DAQ, at {self.link.baudrate} bd?)")
        wait_until(self.clock, replied, timeout, what=f"the reply to {what}", device=device, period=POLL_S,
                   message=message)
        return got[0]

    def check(self, device: str) -> None:
        """Raises the port's failure, if any, naming the port and its finger."""
        err = self.error
        if err is not None:
            text = str(err)
            for prefix in (f"{err.device}: ", f"{self.link.port}: "):
                text = text.removeprefix(prefix)
            raise DeviceConnectionError(f"{self.label}: {text}", device=device) from err


def _literal(text: str) -> str:
    """``text`` as a part of a ``str.format`` string that comes out unchanged (braces doubled)."""
    return text.replace("{", "{{").replace("}", "}}")
