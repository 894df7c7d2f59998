"""Driver benchmarks: OptoForce frames parsed per second, and the Robotiq Modbus round trip on loopback.

    python bench/bench_drivers.py [--seconds 1.0] [--quick]

1. Frames per second of :class:`gws.hal.optoforce.frames.StreamParser` against a straightforward parser in the
   same run (one ``struct.unpack`` and one ``sum`` per frame, byte-by-byte header search, as the small
   ``optoforce`` package does), fed in chunks of 1, 2, 10 and 100 frames (a reader thread that wakes every 2 ms
   gets ~2 frames of a 1 kHz DAQ; a slow consumer gets many). Printed: frames/s of both, the ratio, and the
   share of one core that 3 sensors at 1 kHz (3000 frames/s) take. The same for the whole decode path of the
   driver (parse, timestamp, counts to newtons, align, samples).
2. Modbus round trip (one FC04/FC03 read of the 8 status registers) to the 3F emulator: TCP on 127.0.0.1
   and RTU at 115200 bd over a pty pair.
"""

from __future__ import annotations

import argparse
import statistics
import struct
import sys
import time
from pathlib import Path

import numpy as np

if __package__ in (None, ""):  # run as a script from a checkout: the package is the repository root
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent.parent))

from gws.hal.builders import WallClock  # noqa: E402
from gws.hal.emulators.robotiq_model import Kinematic3F  # noqa: E402
from gws.hal.emulators.robotiq_server import RobotiqServer  # noqa: E402
from gws.hal.optoforce.device import OptoForceSensors  # noqa: E402
from gws.hal.optoforce.frames import ConfigReply, Layout, StreamParser, encode_frame  # noqa: E402
from gws.hal.optoforce.options import SensorSettings  # noqa: E402
from gws.hal.robotiq.device import Robotiq3F  # noqa: E402
from gws.hal.robotiq.transport import rtu_transport, tcp_transport  # noqa: E402

TARGET_FPS = 3 * 1000.0
"""Three sensors at 1 kHz."""


class StructParser:
    """The straightforward baseline: look for the header byte by byte, unpack and check one frame at a time."""

    def __init__(self, layout: Layout) -> None:
        self.header, self.size = layout.header, layout.size
        self.fmt = struct.Struct(f">4BHH{layout.values}hH")
        self.buf = b""

    def feed(self, data: bytes) -> list[tuple[int, ...]]:
        buf = self.buf + data
        out = []
        i = 0
        size, header = self.size, self.header
        while i + size <= len(buf):
            if buf[i:i + 4] != header:
                i += 1
                continue
            frame = buf[i:i + size]
            fields = self.fmt.unpack(frame)
            if sum(frame[:-2]) & 0xFFFF != fields[-1]:
                i += 1
                continue
            out.append(fields[4:-1])
            i += size
        self.buf = buf[i:]
        return out


def stream(layout: Layout, n: int) -> bytes:
    rng = np.random.default_rng(0)
    values = rng.integers(-2000, 2000, (n, layout.values)).tolist()
    return b"".join(encode_frame(layout, i, 0, v) for i, v in enumerate(values))


def frames_per_second(make, data: bytes, chunk_bytes: int, seconds: float, batch: int = 0) -> float:  # noqa: ANN001
    """Feeds ``data`` in chunks, again and again, for about ``seconds``; returns frames/s.

    ``batch`` > 0: the driver's split, ``feed_runs`` per chunk and one ``decode`` per ``batch`` chunks."""
    count, t0 = 0, time.perf_counter()
    chunks = [data[i:i + chunk_bytes] for i in range(0, len(data), chunk_bytes)]
    while True:
        parser = make()
        if isinstance(parser, StructParser):
            for c in chunks:
                count += len(parser.feed(c))
        elif batch:
            pending: list[bytes] = []
            for k, c in enumerate(chunks):
                pending += parser.feed_runs(c)[0]
                if (k + 1) % batch == 0:
                    count += len(parser.decode(pending))
                    pending = []
            count += len(parser.decode(pending))
        else:
            for c in chunks:
                count += len(parser.feed(c)[0])
        elapsed = time.perf_counter() - t0
        if elapsed >= seconds:
            return count / elapsed


class ReplayLink:
    """A stand-in for :class:`~gws.hal.optoforce.transport.SerialLink` that hands out a recorded byte stream
    one chunk per read and answers the configuration frames, so the real driver runs without any I/O."""

    def __init__(self, data: bytes, chunk: int, clock: ReplayClock) -> None:
        self.port, self.baudrate, self.device, self.is_open = "replay", 1_000_000, "sensors", False
        self.data, self.chunk, self.clock = data, chunk, clock
        self.pos = 0
        self.replies = b""

    def open(self) -> None:
        self.is_open = True

    def close(self) -> None:
        self.is_open = False

    def reset_input(self) -> None:
        pass

    def write(self, data: bytes) -> None:
        self.replies += ConfigReply(0).encode()

    def wait_readable(self, timeout: float) -> bool:
        time.sleep(timeout)  # the bench pumps by itself; the reader thread just idles
        return False

    def read_available(self, limit: int = 1 << 16) -> bytes:
        out, self.replies = self.replies, b""
        if self.pos >= len(self.data):
            self.pos = 0  # loop the recording (the counter wraps like the DAQ's)
        out += self.data[self.pos:self.pos + self.chunk]
        self.pos += self.chunk
        self.clock.frames += self.chunk // FRAME_34
        return out


FRAME_34 = Layout.FOUR_CHANNELS.size


class ReplayClock:
    """HAL time = the DAQ time of the newest frame handed out (1 kHz), so nothing is ever overdue."""

    def __init__(self) -> None:
        self.frames = 0

    def now(self) -> float:
        return self.frames / 1000.0

    def sleep(self, dt: float) -> None:
        pass


def driver_frames_per_second(chunk: int, seconds: float) -> float:
    """The whole driver on a 1 kHz 4-channel stream: pump per chunk (the reader thread's share), read()
    every 10 ms of stream (the consumer's share: decode, stamp, newtons, samples). ``read()`` pumps once
    itself, so ``every - 1`` pumps go before it: ``every`` chunks of ``chunk`` frames = 10 ms per read()."""
    data = b"".join(encode_frame(Layout.FOUR_CHANNELS, i, 0, [100 + i % 7] * 12) for i in range(65536))
    clock = ReplayClock()
    link = ReplayLink(data, chunk * FRAME_34, clock)
    settings = SensorSettings(speed=1, sensitivity=((400.0,) * 3,) * 3, zero_on_connect=False)
    sensors = OptoForceSensors([link], clock, settings)  # type: ignore[list-item]
    sensors.connect()
    port = sensors.ports[0]
    every = max(1, 10 // chunk)
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for _ in range(every - 1):
            port.pump()
        n += len(sensors.read())
    fps = n / (time.perf_counter() - t0)
    sensors.disconnect()
    return fps


def bench_parsers(seconds: float) -> None:
    print("OptoForce frames parsed per second (same run, same bytes; frames/s, and the share of one core that "
          "3 sensors at 1 kHz take)")
    print(f"{'frame':>6} {'chunk':>6} | {'struct/frame':>12} | {'feed()':>11} {'ratio':>6} | "
          f"{'driver split':>12} {'ratio':>6} {'core %':>7}")
    for layout in (Layout.ONE_CHANNEL, Layout.FOUR_CHANNELS):
        data = stream(layout, 20_000)
        for chunk in (1, 2, 10, 100):
            size = chunk * layout.size
            base = frames_per_second(lambda lay=layout: StructParser(lay), data, size, seconds)
            feed = frames_per_second(lambda lay=layout: StreamParser(lay), data, size, seconds)
            split = frames_per_second(lambda lay=layout: StreamParser(lay), data, size, seconds,
                                      batch=max(1, 10 // chunk))
            print(f"{layout.size:>4} B {chunk:>6} | {base:>12,.0f} | {feed:>11,.0f} {feed / base:>5.1f}x | "
                  f"{split:>12,.0f} {split / base:>5.1f}x {100 * TARGET_FPS / split:>6.2f}%")
    print("(feed(): check and decode every chunk; driver split: the reader thread checks each chunk, read() "
          "decodes what came in 10 ms at once)")
    for chunk in (1, 2, 10):
        fps = driver_frames_per_second(chunk, seconds)
        print(f"whole driver, 4-channel DAQ at 1 kHz, {chunk} frame(s) per read: {fps:,.0f} frames/s = "
              f"{100 * 1000 / fps:.2f} % of a core for its 1000 frames/s (3 single DAQs: about "
              f"{100 * TARGET_FPS / fps:.2f} %)")


def bench_modbus(reads: int) -> None:
    print(f"\nModbus round trip, {reads} status reads (8 registers) to the 3F emulator")
    for link in ("tcp", "rtu"):
        with RobotiqServer(Kinematic3F(), link=link) as server:
            tr = (tcp_transport(server.host, server.port, timeout=1.0) if link == "tcp"
                  else rtu_transport(server.serial_port, timeout=1.0))
            g = Robotiq3F(tr, WallClock())
            g.connect()
            times = []
            for _ in range(reads):
                t0 = time.perf_counter()
                g.read_raw()
                times.append(time.perf_counter() - t0)
            g.transport.close()
        times.sort()
        print(f"  {server.address if link == 'tcp' else 'Modbus RTU 115200 bd over a pty pair'}: "
              f"median {1e3 * statistics.median(times):.3f} ms, mean {1e3 * statistics.mean(times):.3f} ms, "
              f"p99 {1e3 * times[int(0.99 * len(times))]:.3f} ms")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=1.0, help="per parser measurement (default 1 s)")
    ap.add_argument("--quick", action="store_true", help="0.2 s per measurement, 200 Modbus reads")
    args = ap.parse_args(argv)
    seconds = 0.2 if args.quick else args.seconds
    bench_parsers(seconds)
    bench_modbus(200 if args.quick else 1000)
    return 0


if __name__ == "__main__":
    sys.exit(main())
