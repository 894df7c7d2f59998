"""The OptoForce frame codec and stream parser: the documented frames byte for byte, resynchronisation after
garbage, dropped bytes and bad checksums, and property tests over arbitrary bytes."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gws.hal.optoforce.frames import (
    ConfigReply,
    DaqConfig,
    Layout,
    SerialNumber,
    StreamParser,
    checksum,
    decode_status,
    encode_frame,
    encode_status,
    serial_number_request,
)

ONE, FOUR = Layout.ONE_CHANNEL, Layout.FOUR_CHANNELS


def frames_of(layout: Layout, n: int, start: int = 0) -> list[bytes]:
    rng = np.random.default_rng(start)
    return [encode_frame(layout, start + 10 * i, 0, rng.integers(-32768, 32768, layout.values).tolist())
            for i in range(n)]


def test_headers_sizes_and_checksum_are_the_documented_ones() -> None:
    f = encode_frame(ONE, 0x0102, 0x0304, [1, -1, 256])
    assert f == bytes([0xAA, 0x07, 0x08, 0x0A, 0x01, 0x02, 0x03, 0x04, 0x00, 0x01, 0xFF, 0xFF, 0x01, 0x00]) + \
        checksum(f[:14]).to_bytes(2, "big")
    assert len(f) == 16 and checksum(f[:14]) == sum(f[:14])
    assert encode_frame(FOUR, 0, 0, list(range(12)))[:4] == bytes([170, 7, 8, 28]) and FOUR.size == 34
    assert Layout.SIX_AXES.header == bytes([170, 7, 8, 16]) and Layout.SIX_AXES.size == 22
    with pytest.raises(ValueError, match="carry 3 values"):
        encode_frame(ONE, 0, 0, [1, 2])


def test_the_spec_example_configuration_frame() -> None:
    frame = DaqConfig(speed=1, filter=1, zero=255).encode()
    assert list(frame) == [170, 0, 50, 3, 1, 1, 255, 1, 224]  # [SPI] example, cs = 223 + 1 + 1 + 255
    assert DaqConfig.decode(frame) == DaqConfig(1, 1, 255)
    with pytest.raises(ValueError, match="bad checksum"):
        DaqConfig.decode(frame[:-1] + b"\x00")
    assert list(ConfigReply(0).encode()) == [170, 0, 80, 1, 0, 0, 251]
    assert serial_number_request() == bytes([0xAB, 0x00, 0x12, 0x08, 0x00, 0xC5])  # [SH] request_serial_number


def test_status_word_fields() -> None:
    s = decode_status(514)  # [SPI]: Fx overload on sensor #2
    assert s.overload == (True, False, False, False, False, False) and s.sensor == 2 and not s.error
    assert "overload on Fx" in s.describe() and "#2" in s.describe()
    temp = decode_status(0b011 << 10)
    assert temp.sensor_error == 3 and "temperature" in temp.describe()  # 011, not 100 as [AK] has it
    assert decode_status(0b001 << 13).daq_error == 1 and decode_status(0b010 << 13).describe() == "communication error"
    assert decode_status(0x0008).multiple
    word = encode_status(daq_error=2, sensor_error=1, overload=(False, True, True), multiple=True, sensor=3)
    back = decode_status(word)
    assert (back.daq_error, back.sensor_error, back.overload[:3], back.multiple, back.sensor) == (
        2, 1, (False, True, True), True, 3)


def test_frames_split_anywhere_parse_the_same() -> None:
    frames = frames_of(ONE, 20)
    data = b"".join(frames)
    whole = StreamParser(ONE).feed(data)[0]
    p = StreamParser(ONE)
    parts = [p.feed(data[i:i + 1])[0] for i in range(len(data))]
    counters = np.concatenate([x.counter for x in parts])
    values = np.concatenate([x.values for x in parts])
    assert counters.tolist() == whole.counter.tolist() == [10 * i for i in range(20)]
    assert np.array_equal(values, whole.values) and whole.values.dtype == np.int16


def test_resynchronises_after_garbage_a_dropped_byte_and_a_bad_checksum() -> None:
    f = frames_of(ONE, 6)
    bad = bytearray(f[3])
    bad[-1] ^= 0xFF
    data = b"\x00\xaa\x07\xaa" + f[0] + f[1][:7] + f[1][8:] + f[2] + bytes(bad) + b"\xaa\x07\x08" + f[4] + f[5]
    p = StreamParser(ONE)
    frames, _ = p.feed(data)
    assert frames.counter.tolist() == [0, 20, 40, 50]
    assert p.stats.frames == 4 and p.stats.bad_checksums >= 2 and p.stats.skipped_bytes > 0


def test_replies_between_frames_and_other_layouts_skipped() -> None:
    f = frames_of(FOUR, 3)
    other = encode_frame(ONE, 5, 0, [1, 2, 3])
    data = f[0] + ConfigReply(2).encode() + f[1] + other + SerialNumber("AB123456").encode() + f[2]
    p = StreamParser(FOUR)
    frames, replies = p.feed(data)
    assert frames.counter.tolist() == [0, 10, 20] and frames.values.shape == (3, 12)
    assert replies == [ConfigReply(2), SerialNumber("AB123456")] and not replies[0].ok


def test_long_runs_take_the_vectorised_path_and_agree_with_the_scalar_one() -> None:
    frames = frames_of(FOUR, 100)
    corrupted = bytearray(b"".join(frames))
    corrupted[34 * 50 + 20] ^= 0x01  # frame 50's payload: its checksum no longer matches
    fast = StreamParser(FOUR).feed(bytes(corrupted))[0]
    slow_parser = StreamParser(FOUR)
    slow = [slow_parser.feed(bytes(corrupted[i:i + 34]))[0] for i in range(0, len(corrupted), 34)]
    assert fast.counter.tolist() == np.concatenate([x.counter for x in slow]).tolist()
    assert 500 not in fast.counter.tolist() and len(fast) == 99


def test_the_buffer_never_grows_without_bound() -> None:
    p = StreamParser(ONE, max_buffer=64)
    p.feed(b"\xaa\x00\x50\x01")  # a reply header waiting for its rest
    for _ in range(10):
        p.feed(b"\xaa\x07\x08\x0a" + b"\x00" * 10)  # never complete frames with bad checksums
    assert len(p._buf) <= 64


layouts = st.sampled_from([ONE, FOUR])


@settings(max_examples=200, deadline=None, derandomize=True)
@given(layouts, st.binary(max_size=400), st.integers(1, 50))
def test_arbitrary_bytes_never_raise_and_only_valid_frames_come_out(layout: Layout, data: bytes, chunk: int) -> None:
    p = StreamParser(layout)
    for i in range(0, len(data), chunk):
        frames, replies = p.feed(data[i:i + chunk])
        for k in range(len(frames)):
            raw = encode_frame(layout, int(frames.counter[k]), int(frames.status[k]), frames.values[k].tolist())
            assert raw in data  # a frame is accepted only as it stands in the input, checksum and all


frame_lists = st.lists(st.tuples(st.integers(0, 0xFFFF), st.integers(0, 0xFFFF),
                                 st.lists(st.integers(-32768, 32767), min_size=12, max_size=12)),
                       min_size=1, max_size=12)
clean_garbage = st.binary(max_size=20).map(lambda b: b.replace(b"\xaa", b"\x55"))


@settings(max_examples=200, deadline=None, derandomize=True)
@given(layouts, frame_lists, st.lists(clean_garbage, min_size=12, max_size=12))
def test_every_frame_is_found_between_garbage(layout: Layout, specs: list, gaps: list[bytes]) -> None:
    frames = [encode_frame(layout, c, s, v[:layout.values]) for c, s, v in specs]
    data = b"".join(g + f for g, f in zip(gaps, frames, strict=False))
    got = StreamParser(layout).feed(data)[0]
    assert got.counter.tolist() == [c for c, _, _ in specs]
    assert got.values.tolist() == [v[:layout.values] for _, _, v in specs]


@settings(max_examples=200, deadline=None, derandomize=True)
@given(layouts, frame_lists, st.data())
def test_dropped_bytes_lose_at_most_the_frames_they_touch(layout: Layout, specs: list, data: st.DataObject) -> None:
    frames = [encode_frame(layout, c, s, v[:layout.values]) for c, s, v in specs]
    stream = bytearray(b"".join(frames))
    drops = sorted(set(data.draw(st.lists(st.integers(0, len(stream) - 1), max_size=3))), reverse=True)
    for d in drops:
        del stream[d]
    got = StreamParser(layout).feed(bytes(stream))[0]
    originals = {(c, s, tuple(v[:layout.values])) for c, s, v in specs}
    accepted = [(int(c), int(s), tuple(v.tolist())) for c, s, v in zip(got.counter, got.status, got.values,
                                                                         strict=True)]
    assert all(a in originals for a in accepted)  # never a wrong frame
    assert len(accepted) >= len(frames) - 2 * len(drops)  # a cut frame, and at most the next one
