"""Sensor soak: three OptoForce DAQ emulators at 1 kHz on ptys, read by the real driver for minutes.

Each emulator (:class:`~gws.hal.emulators.optoforce_pty.StreamingDaq`, its own thread, as in
``tests/test_optoforce_device.py``) streams 16-byte frames at the DAQ's 1000 Hz setting with the filter off
and a sensitivity of 1 count/N, and writes the frame's number into its forces (Fx = n mod 30000 counts,
Fy = n // 30000), so every decoded frame says which one it is. The driver
(:class:`~gws.hal.optoforce.device.OptoForceSensors` on the wall clock, its reader thread per port) is
polled with ``read()`` every ``--poll-ms``, like a control loop. Measured per sensor:

- **losses**: frames written after the first one decoded, against frames decoded (gaps and repeats in the
  numbers are counted too);
- **latency**: from the emulator handing a frame to the pty to ``read()`` having decoded it (percentiles
  from a 0.1 ms histogram, so the bench itself does not grow);
- **memory**: the process' RSS (``/proc/self/status``) every second; the slope is a least-squares fit
  after the first tenth of the run (imports, first allocations).

    python bench/soak_sensors.py --minutes 10          # the long run; --seconds for a short one
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass, field

import numpy as np
from _timing import rss_kib

from gws.hal.builders import WallClock
from gws.hal.emulators.optoforce_pty import DaqEmulator, StreamingDaq
from gws.hal.optoforce.device import OptoForceSensors, make_sensors
from gws.hal.optoforce.options import SensorSettings
from gws.hal.optoforce.port import DaqPort

FINGERS = 3
SPLIT = 30000
"""A frame's number n is sent as Fx = n mod SPLIT and Fy = n // SPLIT counts (both within int16)."""
RING = 1 << 17
"""Write times kept per emulator (131 s at 1 kHz): far more than any frame stays in transit."""
BIN_S = 1e-4
BINS = 20000
"""Latency histogram: 0.1 ms bins up to 2 s (the last bin holds anything slower)."""


class NumberedSource:
    """Forces that carry the number of the sample (one frame per sample at the 1 kHz setting)."""

    def __init__(self) -> None:
        self.n = 0
        self._row = np.zeros((1, 3))

    def __call__(self, t: float) -> np.ndarray:
        n = self.n
        self.n += 1
        self._row[0, 0], self._row[0, 1] = n % SPLIT, n // SPLIT
        return self._row


class StampedDaq(StreamingDaq):
    """A streaming DAQ that notes when each frame is handed to the pty (ring of monotonic times by number)."""

    def __init__(self) -> None:
        self.source_n = NumberedSource()
        super().__init__(DaqEmulator(1, np.ones((1, 3))), self.source_n)
        self.written_at = np.full(RING, np.nan)  # written now: np.zeros' pages would become resident as they fill
        self.stamped = 0

    def emit(self, data: bytes) -> None:
        frames = self.emulator._frames  # this thread made them: frames [stamped, frames) are in ``data``
        if frames > self.stamped:
            idx = np.arange(self.stamped, frames) % RING
            self.written_at[idx] = time.monotonic()
            self.stamped = frames
        super().emit(data)

    def stop_streaming(self) -> None:
        """Stops the stream but keeps the pty open (what is in transit can still be read)."""
        self._stop.set()
        self._thread.join(1.0)
        self.emit(b"")  # whatever the emulator still held back


@dataclass
class SensorTally:
    """What one port's decoded frames said."""

    first: int | None = None
    decoded: int = 0
    gaps: int = 0
    repeats: int = 0
    expect: int = 0
    hist: np.ndarray = field(default_factory=lambda: np.zeros(BINS, dtype=np.int64))
    max_s: float = 0.0

    def add(self, numbers: np.ndarray, written_at: np.ndarray, now: float) -> None:
        if not len(numbers):
            return
        if self.first is None:
            self.first = self.expect = int(numbers[0])
        step = np.diff(numbers, prepend=self.expect - 1)
        self.gaps += int((step > 1).sum())
        self.repeats += int((step < 1).sum())
        self.expect = int(numbers[-1]) + 1
        self.decoded += len(numbers)
        lat = now - written_at[numbers % RING]
        self.max_s = max(self.max_s, float(lat.max()))
        self.hist += np.bincount(np.clip((lat / BIN_S).astype(np.int64), 0, BINS - 1), minlength=BINS)

    def percentile_ms(self, q: float) -> float:
        cum = np.cumsum(self.hist)
        if not cum[-1]:
            return float("nan")
        k = int(np.searchsorted(cum, q / 100.0 * cum[-1]))
        return (k + 1) * BIN_S * 1e3  # the bin's upper edge


@dataclass
class SoakResult:
    seconds: float
    poll_s: float
    written: list[int]
    """Per sensor: frames written from the first decoded one on."""
    tallies: list[SensorTally]
    samples: int
    """3-finger samples ``read()`` returned."""
    dropped_bytes: list[int]
    """Per emulator: bytes it dropped because the pty was full (the host did not read)."""
    rss_t: np.ndarray
    rss_kib: np.ndarray
    driver_stats: dict

    @property
    def lost(self) -> list[int]:
        return [w - t.decoded for w, t in zip(self.written, self.tallies, strict=True)]

    def latency_ms(self, q: float) -> float:
        merged = SensorTally(hist=np.sum([t.hist for t in self.tallies], axis=0))
        return merged.percentile_ms(q)

    @property
    def latency_max_ms(self) -> float:
        return 1e3 * max(t.max_s for t in self.tallies)

    def rss_slope_kib_per_min(self, skip: float = 0.1) -> float:
        """Least-squares slope of the RSS after the first ``skip`` of the run."""
        keep = self.rss_t >= skip * self.rss_t[-1]
        if keep.sum() < 3:
            return float("nan")
        return float(np.polyfit(self.rss_t[keep], self.rss_kib[keep], 1)[0] * 60.0)

    def rss_after_warmup_kib(self, skip: float = 0.1) -> int:
        return int(self.rss_kib[self.rss_t >= skip * self.rss_t[-1]][0])


def _watch(port: DaqPort, daq: StampedDaq, tally: SensorTally) -> None:
    """Counts the frames this port decodes, as the driver takes them from the port (its own ``take``)."""
    take = port.take

    def counted() -> list:
        chunks = take()
        now = time.monotonic()
        for c in chunks:
            v = np.rint(c.values[:, :2]).astype(np.int64)
            tally.add(v[:, 0] + SPLIT * v[:, 1], daq.written_at, now)
        return chunks

    port.take = counted  # type: ignore[method-assign]


def soak(seconds: float, poll_s: float = 0.005, rss_every_s: float = 1.0,
         progress: bool = False) -> SoakResult:
    """Runs the soak (module docstring) for ``seconds``."""
    daqs = [StampedDaq().start() for _ in range(FINGERS)]
    settings = SensorSettings(speed=1, filter=0, sensitivity=((1.0, 1.0, 1.0),) * 3, zero_on_connect=False)
    sensors: OptoForceSensors = make_sensors([d.port for d in daqs], settings, WallClock())
    tallies = [SensorTally() for _ in daqs]
    samples = 0
    rss_t: list[float] = []
    rss: list[int] = []
    try:
        sensors.connect()
        for port, daq, tally in zip(sensors.ports, daqs, tallies, strict=True):
            _watch(port, daq, tally)
        t0 = time.monotonic()
        next_rss = t0
        next_print = t0 + 60.0
        end = t0 + seconds
        while True:
            now = time.monotonic()
            if now >= next_rss:
                rss_t.append(now - t0)
                rss.append(rss_kib())
                next_rss += rss_every_s
            if progress and now >= next_print:
                print(f"  {now - t0:6.0f} s: {[t.decoded for t in tallies]} frames, RSS {rss[-1]} KiB",
                      flush=True)
                next_print += 60.0
            if now >= end:
                break
            samples += len(sensors.read())
            time.sleep(max(0.0, poll_s - (time.monotonic() - now)))
        for d in daqs:
            d.stop_streaming()
        drain_end = time.monotonic() + 0.2  # within the driver's dead-sensor timeout (0.5 s)
        while time.monotonic() < drain_end:
            samples += len(sensors.read())
            time.sleep(poll_s)
        rss_t.append(time.monotonic() - t0)
        rss.append(rss_kib())
        stats = sensors.stats()
        elapsed = end - t0
    finally:
        sensors.disconnect()
        for d in daqs:
            d.close()
    written = [d.emulator._frames - (t.first or 0) for d, t in zip(daqs, tallies, strict=True)]
    return SoakResult(elapsed, poll_s, written, tallies, samples, [d.dropped_bytes for d in daqs], np.array(rss_t),
                      np.array(rss, dtype=np.float64), stats)


def report(r: SoakResult) -> str:
    lines = [f"sensor soak: 3 DAQs x 1 kHz through ptys for {r.seconds:.0f} s ({r.seconds / 60:.1f} min), "
             f"read() every {r.poll_s * 1e3:g} ms"]
    for i, (w, t, lost, drop) in enumerate(zip(r.written, r.tallies, r.lost, r.dropped_bytes, strict=True)):
        lines.append(f"  sensor {'ABC'[i]}: {w} frames written, {t.decoded} decoded, lost {lost}, gaps {t.gaps}, "
                     f"repeats {t.repeats}, emulator dropped {drop} bytes; latency p50 {t.percentile_ms(50):.1f} "
                     f"ms, p99 {t.percentile_ms(99):.1f} ms, max {1e3 * t.max_s:.1f} ms")
    lines.append(f"  all: latency p50 {r.latency_ms(50):.1f} ms, p99 {r.latency_ms(99):.1f} ms, p99.9 "
                 f"{r.latency_ms(99.9):.1f} ms, max {r.latency_max_ms:.1f} ms; {r.samples} samples from read()")
    lines.append(f"  RSS start {r.rss_kib[0] / 1024:.1f} MiB, after warm-up {r.rss_after_warmup_kib() / 1024:.1f} "
                 f"MiB, end {r.rss_kib[-1] / 1024:.1f} MiB; slope {r.rss_slope_kib_per_min():+.1f} KiB/min "
                 f"({len(r.rss_kib)} samples)")
    ports = r.driver_stats["ports"]
    lines.append("  driver: " + "; ".join(f"{k}: {v['frames']} frames, {v['bad_checksums']} bad checksums, "
                                          f"{v['clock_corrections']} clock corrections" for k, v in ports.items()))
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=10.0, help="how long (default 10)")
    ap.add_argument("--seconds", type=float, help="how long, in seconds (instead of --minutes)")
    ap.add_argument("--poll-ms", type=float, default=5.0, help="period of read() (default 5 ms)")
    args = ap.parse_args(argv)
    seconds = args.seconds if args.seconds is not None else 60.0 * args.minutes
    r = soak(seconds, args.poll_ms / 1e3, progress=seconds >= 120)
    print(report(r))
    ok = not any(r.lost) and not any(t.gaps or t.repeats for t in r.tallies)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
