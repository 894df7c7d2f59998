"""The OptoForce DAQ's serial protocol as data: frame layouts, checksum, status word, configuration frame, and a
stream parser that resynchronises on the header. Pure bytes <-> fields, no I/O
(docs/hardware.md#optoforce-sensors-and-daq).

Everything is big-endian. A data frame is a 4-byte header, a u16 sample counter (the DAQ samples at 1 kHz
and counts every sample), a u16 status word, int16 forces (3 per channel) and a u16 checksum equal to the
sum of all the bytes before it:

==================  ======  ==============================================
header              bytes   body
==================  ======  ==============================================
``AA 07 08 0A``     16      1 channel: Fx, Fy, Fz
``AA 07 08 1C``     34      4 channels: Fx1, Fy1, Fz1 ... Fz4
``AA 07 08 10``     22      1 channel, 6 axes (Fx, Fy, Fz, Tx, Ty, Tz)
==================  ======  ==============================================

The configuration frame ``AA 00 32 03 speed filter zero cs_hi cs_lo`` (9 bytes) is answered by
``AA 00 50 01 X cs_hi cs_lo`` (X = 0: accepted); ``AB 00 12 08 cs_hi cs_lo`` asks for the serial number,
answered by ``AA 00 12 08`` + 8 ASCII bytes + checksum (14 bytes).

:class:`StreamParser` takes bytes as they come and returns the data frames (as numpy arrays, many frames
per call) and the replies. After garbage, a dropped byte or a bad checksum it looks for the next header
byte by byte; a frame is accepted only with a known header and a correct checksum. It never raises.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from enum import Enum

import numpy as np

SYNC = 0xAA


class Layout(Enum):
    """A data-frame layout: its header, total length and number of int16 values."""

    ONE_CHANNEL = (b"\xaa\x07\x08\x0a", 16, 3)
    FOUR_CHANNELS = (b"\xaa\x07\x08\x1c", 34, 12)
    SIX_AXES = (b"\xaa\x07\x08\x10", 22, 6)

    def __init__(self, header: bytes, size: int, values: int) -> None:
        self.header = header
        self.size = size
        self.values = values

    @property
    def channels(self) -> int:
        """Sensors (3-axis channels) in one frame; the 6-axis frame is one sensor."""
        return {16: 1, 34: 4, 22: 1}[self.size]


CONFIG_HEADER = b"\xaa\x00\x32\x03"
CONFIG_SIZE = 9
CONFIG_REPLY_HEADER = b"\xaa\x00\x50\x01"
CONFIG_REPLY_SIZE = 7
SERIAL_REQUEST_HEADER = b"\xab\x00\x12\x08"
SERIAL_REQUEST_SIZE = 6
SERIAL_REPLY_HEADER = b"\xaa\x00\x12\x08"
SERIAL_REPLY_SIZE = 14

SPEEDS = {1: 1000.0, 3: 333.0, 10: 100.0, 33: 30.0, 100: 10.0}
"""Speed code -> frames per second (the code is the sample period in ms); 0 stops the stream."""
FILTER_HZ = {0: 0.0, 1: 500.0, 2: 150.0, 3: 50.0, 4: 15.0, 5: 5.0, 6: 1.5}
"""Filter code -> low-pass cut-off (Hz); 0 = no filter."""
FILTERS = {code: f"{hz:g} Hz" if hz else "none" for code, hz in FILTER_HZ.items()}
"""Filter code -> its name ("none", "500 Hz", ... "1.5 Hz")."""
ZERO_SET = 255
"""Zero code: take the current reading as zero (tare) ..."""
ZERO_CLEAR = 0
"""... or remove that offset again. Two ZERO_SETs in a row do not re-tare: clear in between, 2 ms apart."""
COUNTER_HZ = 1000.0
"""The sample counter counts the DAQ's internal 1 kHz samples."""


def checksum(data: bytes | bytearray | memoryview) -> int:
    """The u16 sum of ``data``'s bytes."""
    return sum(data) & 0xFFFF


def checksum_ok(frame: bytes | bytearray | memoryview) -> bool:
    """Whether ``frame`` ends in the u16 (big-endian) checksum of the bytes before it."""
    return len(frame) >= 2 and checksum(frame[:-2]) == int.from_bytes(frame[-2:], "big")


def _with_checksum(body: bytes) -> bytes:
    return body + struct.pack(">H", checksum(body))


# --- data frames --------------------------------------------------------------------------------------------
def encode_frame(layout: Layout, counter: int, status: int, values: tuple[int, ...] | list[int]) -> bytes:
    """One data frame (counter and status wrap to 16 bits; values must fit int16)."""
    if len(values) != layout.values:
        raise ValueError(f"{layout.name} frames carry {layout.values} values, got {len(values)}")
    body = layout.header + struct.pack(f">HH{layout.values}h", counter & 0xFFFF, status & 0xFFFF, *values)
    return _with_checksum(body)


@dataclass(frozen=True)
class SensorStatus:
    """The status word [SPI p.3]. ``overload`` is per axis Fx, Fy, Fz, Tx, Ty, Tz."""

    daq_error: int
    """Bits 15-13: 0 none, 1 DAQ error, 2 communication error."""
    sensor_error: int
    """Bits 12-10: 0 none, 1 not detected, 2 sensor failure, 3 temperature error."""
    overload: tuple[bool, bool, bool, bool, bool, bool]
    multiple: bool
    """Bit 3: more than one sensor has an error."""
    sensor: int
    """Bits 2-0: the failing (or overloaded) sensor, 1-4; 0 = not given."""

    @property
    def error(self) -> bool:
        return bool(self.daq_error or self.sensor_error)

    @property
    def overloaded(self) -> bool:
        return any(self.overload)

    def describe(self) -> str:
        parts = []
        if self.daq_error:
            parts.append(DAQ_ERRORS.get(self.daq_error, f"DAQ error code {self.daq_error}"))
        if self.sensor_error:
            parts.append(SENSOR_ERRORS.get(self.sensor_error, f"sensor error code {self.sensor_error}"))
        if self.overloaded:
            axes = ", ".join(a for a, on in zip(AXES, self.overload, strict=True) if on)
            parts.append(f"overload on {axes}")
        if self.multiple:
            parts.append("more than one sensor has an error")
        where = f" (sensor #{self.sensor})" if self.sensor else ""
        return ("; ".join(parts) or "ok") + where


AXES = ("Fx", "Fy", "Fz", "Tx", "Ty", "Tz")
DAQ_ERRORS = {1: "DAQ error", 2: "communication error"}
SENSOR_ERRORS = {1: "sensor not detected", 2: "sensor failure", 3: "temperature error"}
DAQ_ERROR_SHIFT = 13
DAQ_ERROR_MASK = 0x7 << DAQ_ERROR_SHIFT
"""Bits 15-13: the DAQ error code."""
SENSOR_ERROR_SHIFT = 10
SENSOR_ERROR_MASK = 0x7 << SENSOR_ERROR_SHIFT
"""Bits 12-10: the sensor error code. A frame with any DAQ or sensor error bit set carries no valid forces."""
OVERLOAD_MASK = 0x03F0
"""Bits 9-4: overload on Fx, Fy, Fz, Tx, Ty, Tz."""
MULTIPLE_BIT = 0x0008
SENSOR_MASK = 0x0007
"""Bits 2-0: the sensor (1-4) an error or overload is about; 0 = not given."""


def decode_status(word: int) -> SensorStatus:
    """Any 16-bit word is a valid status (example [SPI]: 514 = Fx overload on sensor #2)."""
    w = int(word) & 0xFFFF
    overload = tuple(bool(w & (1 << bit)) for bit in range(9, 3, -1))
    return SensorStatus((w & DAQ_ERROR_MASK) >> DAQ_ERROR_SHIFT, (w & SENSOR_ERROR_MASK) >> SENSOR_ERROR_SHIFT,
                        overload, bool(w & MULTIPLE_BIT), w & SENSOR_MASK)  # type: ignore[arg-type]


def encode_status(daq_error: int = 0, sensor_error: int = 0, overload: tuple[bool, ...] = (), multiple: bool = False,
                  sensor: int = 0) -> int:
    """The status word from its fields (for emulators and tests)."""
    word = (daq_error << DAQ_ERROR_SHIFT) & DAQ_ERROR_MASK
    word |= (sensor_error << SENSOR_ERROR_SHIFT) & SENSOR_ERROR_MASK
    word |= (MULTIPLE_BIT if multiple else 0) | (sensor & SENSOR_MASK)
    for i, on in enumerate(overload[:6]):
        if on:
            word |= 1 << (9 - i)
    return word


# --- configuration --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class DaqConfig:
    """The configuration frame's three settings (codes, see :data:`SPEEDS`, :data:`FILTERS`, ``ZERO_*``)."""

    speed: int = 10
    filter: int = 4
    zero: int = ZERO_CLEAR

    def encode(self) -> bytes:
        for name, value in (("speed", self.speed), ("filter", self.filter), ("zero", self.zero)):
            if not 0 <= value <= 255:
                raise ValueError(f"DAQ config {name} = {value} is outside 0..255")
        return _with_checksum(CONFIG_HEADER + bytes((self.speed, self.filter, self.zero)))

    @classmethod
    def decode(cls, frame: bytes) -> DaqConfig:
        """Parses a configuration frame; raises ``ValueError`` for a wrong header, length or checksum."""
        if len(frame) != CONFIG_SIZE or frame[:4] != CONFIG_HEADER:
            raise ValueError(f"not a configuration frame: {frame.hex(' ')}")
        if not checksum_ok(frame):
            raise ValueError(f"configuration frame with a bad checksum: {frame.hex(' ')}")
        return cls(frame[4], frame[5], frame[6])


@dataclass(frozen=True)
class ConfigReply:
    """The DAQ's answer to a configuration frame; ``code`` 0 = accepted."""

    code: int

    @property
    def ok(self) -> bool:
        return self.code == 0

    def encode(self) -> bytes:
        return _with_checksum(CONFIG_REPLY_HEADER + bytes((self.code & 0xFF,)))


@dataclass(frozen=True)
class SerialNumber:
    """The reply to a serial-number request."""

    text: str

    def encode(self) -> bytes:
        raw = self.text.encode("ascii", "replace")[:8].ljust(8, b" ")
        return _with_checksum(SERIAL_REPLY_HEADER + raw)


def serial_number_request() -> bytes:
    return _with_checksum(SERIAL_REQUEST_HEADER)


Reply = ConfigReply | SerialNumber


# --- the stream parser ----------------------------------------------------------------------------------------
@dataclass
class Frames:
    """Data frames decoded from one :meth:`StreamParser.feed`, oldest first: ``counter`` and ``status``
    (uint16, shape (n,)), ``values`` (int16, shape (n, values per frame))."""

    counter: np.ndarray
    status: np.ndarray
    values: np.ndarray

    def __len__(self) -> int:
        return int(self.counter.shape[0])


@dataclass
class ParserStats:
    frames: int = 0
    bad_checksums: int = 0
    skipped_bytes: int = 0
    """Bytes dropped while looking for a header (garbage, cut frames)."""
    replies: int = 0


VECTOR_MIN = 24
"""Runs of at least this many frames are checked with numpy, shorter ones one by one (the break-even point)."""


class StreamParser:
    """Incremental parser for the data frames of one ``layout`` and the replies, with resynchronisation.

    ``feed(data)`` returns ``(frames, replies)``; incomplete bytes at the end wait for the next call.
    Frames of another data layout are skipped (counted in ``stats.skipped_bytes``)."""

    def __init__(self, layout: Layout) -> None:
        self.layout = layout
        self.stats = ParserStats()
        self._buf = bytearray()
        n = layout.values
        self._dtype = np.dtype([("h", "V4"), ("counter", ">u2"), ("status", ">u2"), ("values", ">i2", (n,)),
                                ("cs", ">u2")])
        self._header = np.frombuffer(layout.header, dtype=np.uint8)
        self._others = {lay.header: lay.size for lay in Layout if lay is not layout}

    def reset(self) -> None:
        self._buf.clear()

    def feed(self, data: bytes | bytearray | memoryview) -> tuple[Frames, list[Reply]]:
        """Parses ``data`` (after what is left of earlier calls) into frames and replies."""
        runs, replies = self.feed_runs(data)
        return self.decode(runs), replies

    def feed_runs(self, data: bytes | bytearray | memoryview) -> tuple[list[bytes], list[Reply]]:
        """Like :meth:`feed` but without decoding: the raw bytes of each run of consecutive valid frames.

        Checking a frame costs a slice compare and a sum; :meth:`decode` later turns any number of runs into
        arrays in one numpy call. A reader that wakes for every USB packet (one or two frames) uses this."""
        size, header = self.layout.size, self.layout.header
        if not self._buf and data and len(data) % size == 0:  # the usual case: whole frames, nothing left over
            whole = bytes(data)
            n = len(whole) // size
            if (self._vector_run(whole, 0, n) if n >= VECTOR_MIN else self._scalar_run(whole, 0, n)) == n:
                self.stats.frames += n
                return [whole], []
        buf = self._buf
        buf += data
        runs: list[bytes] = []
        replies: list[Reply] = []
        pos, end = 0, len(buf)
        while end - pos >= 4:
            if buf[pos] != SYNC:
                nxt = buf.find(b"\xaa", pos + 1)
                skip_to = end if nxt < 0 else nxt
                self.stats.skipped_bytes += skip_to - pos
                pos = skip_to
                continue
            if buf[pos:pos + 4] == header:
                avail = (end - pos) // size
                if avail == 0:
                    break
                run = self._vector_run(buf, pos, avail) if avail >= VECTOR_MIN else self._scalar_run(buf, pos, avail)
                if run:
                    runs.append(bytes(buf[pos:pos + run * size]))
                    self.stats.frames += run
                    pos += run * size
                if run < avail and buf[pos:pos + 4] == header:
                    # a frame with our header and a bad checksum (cut by a dropped byte, or corrupted)
                    self.stats.bad_checksums += 1
                    self.stats.skipped_bytes += 1
                    pos += 1
                continue
            taken = self._other(buf, pos, end, bytes(buf[pos:pos + 4]), replies)
            if taken < 0:
                break  # a reply or frame that is not complete yet
            pos += taken
        del buf[:pos]  # what is left is shorter than the largest frame: the buffer never grows without bound
        return runs, replies

    def decode(self, runs: list[bytes]) -> Frames:
        """Runs of valid frames (from :meth:`feed_runs`) as arrays, in order."""
        n = self.layout.values
        if not runs:
            return Frames(np.zeros(0, np.uint16), np.zeros(0, np.uint16), np.zeros((0, n), np.int16))
        rec = np.frombuffer(runs[0] if len(runs) == 1 else b"".join(runs), dtype=self._dtype)
        return Frames(rec["counter"].astype(np.uint16), rec["status"].astype(np.uint16),
                      rec["values"].astype(np.int16))

    def _scalar_run(self, buf: bytes | bytearray, pos: int, avail: int) -> int:
        """How many frames from ``pos`` have our header and a correct checksum, checked one by one."""
        size, header = self.layout.size, self.layout.header
        cs = size - 2
        i, end = pos, pos + avail * size
        while i < end:
            if buf[i:i + 4] != header or sum(buf[i:i + cs]) & 0xFFFF != (buf[i + cs] << 8 | buf[i + cs + 1]):
                break
            i += size
        return (i - pos) // size

    def _vector_run(self, buf: bytes | bytearray, pos: int, avail: int) -> int:
        """The same check for many frames at once, with numpy."""
        size = self.layout.size
        raw = np.frombuffer(buf, dtype=np.uint8, count=avail * size, offset=pos).reshape(avail, size)
        ok = np.all(raw[:, :4] == self._header, axis=1)
        sums = raw[:, :size - 2].sum(axis=1, dtype=np.uint32) & 0xFFFF
        stored = (raw[:, size - 2].astype(np.uint32) << 8) | raw[:, size - 1]
        ok &= sums == stored
        return avail if bool(ok.all()) else int(np.argmin(ok))

    def _other(self, buf: bytearray, pos: int, end: int, head: bytes, replies: list[Reply]) -> int:
        """Bytes used at ``pos`` for a reply or another layout's frame; -1 = wait for more; 1 = not a header."""
        if head == CONFIG_REPLY_HEADER:
            size = CONFIG_REPLY_SIZE
        elif head == SERIAL_REPLY_HEADER:
            size = SERIAL_REPLY_SIZE
        elif head in self._others:
            size = self._others[head]
        else:
            self.stats.skipped_bytes += 1
            return 1
        if end - pos < size:
            return -1
        frame = bytes(buf[pos:pos + size])
        if not checksum_ok(frame):
            self.stats.bad_checksums += 1
            self.stats.skipped_bytes += 1
            return 1
        if head == CONFIG_REPLY_HEADER:
            replies.append(ConfigReply(frame[4]))
        elif head == SERIAL_REPLY_HEADER:
            replies.append(SerialNumber(frame[4:12].decode("ascii", "replace").strip()))
        else:
            self.stats.skipped_bytes += size  # a valid frame of another layout: not ours
            return size
        self.stats.replies += 1
        return size

