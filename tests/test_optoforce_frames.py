"""The OptoForce frame codec and stream parser: the documented frames byte for byte, resynchronisation after
garbage, dropped bytes and bad checksums, and property tests over arbitrary bytes."""

from __future__ import annotations

import numpy as np
import pytest
from fuzzing import fuzz_examples
from hypothesis import given, settings
from hypothesis import strategies as st

from gws.hal.optoforce.frames import (
    VECTOR_MIN,
    ConfigReply,
    DaqConfig,
    Layout,
    SerialNumber,
    StreamParser,
    checksum,
    checksum_ok,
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
    assert len(f) == 16 and checksum(f[:14]) == sum(f[:14]) and checksum_ok(f)
    assert not checksum_ok(f[:-1] + bytes([f[-1] ^ 0x01])) and not checksum_ok(f[1:])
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
    n = VECTOR_MIN + 6  # the whole stream at once takes the vectorised path, byte by byte the scalar one
    frames = frames_of(ONE, n)
    data = b"".join(frames)
    whole = StreamParser(ONE).feed(data)[0]
    p = StreamParser(ONE)
    parts = [p.feed(data[i:i + 1])[0] for i in range(len(data))]
    counters = np.concatenate([x.counter for x in parts])
    values = np.concatenate([x.values for x in parts])
    assert counters.tolist() == whole.counter.tolist() == [10 * i for i in range(n)]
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


LONGEST = max(lay.size for lay in Layout)
"""What the parser may hold back between calls: less than the longest frame (an incomplete one of any layout)."""


def test_the_buffer_never_grows_without_bound() -> None:
    rng = np.random.default_rng(7)
    heads = [lay.header for lay in Layout] + [b"\xaa\x00\x50\x01", b"\xaa\x00\x12\x08", b"\xaa"]
    for layout in (ONE, FOUR):
        p = StreamParser(layout)
        p.feed(b"\xaa\x00\x50\x01")  # a reply header waiting for its rest
        good = b"".join(frames_of(FOUR, 5) + frames_of(ONE, 5))
        most = 0
        for k in range(3000):
            pick = rng.integers(4)
            if pick == 0:  # random bytes, a third of them header bytes
                raw = rng.integers(256, size=int(rng.integers(1, 80)), dtype=np.uint8)
                raw[rng.random(raw.size) < 0.33] = 0xAA
                part = raw.tobytes()
            elif pick == 1:  # a header of any kind, cut anywhere
                head = heads[int(rng.integers(len(heads)))]
                part = (head + rng.bytes(40))[:int(rng.integers(1, 40))]
            else:  # valid frames of both layouts, cut anywhere
                a, b = sorted(rng.integers(len(good) + 1, size=2))
                part = good[a:b]
            p.feed(part)
            most = max(most, len(p._buf))
            assert len(p._buf) < LONGEST, (layout, k, bytes(p._buf).hex(" "))
        assert most >= layout.size - 4  # the input did leave cut frames behind
    assert LONGEST == FOUR.size


layouts = st.sampled_from([ONE, FOUR])


def flipped(frame: bytes) -> bytes:
    """``frame`` with its checksum's low byte changed (every other byte as it was)."""
    return frame[:-1] + bytes([frame[-1] ^ 0x5A])


frame_lists = st.lists(st.tuples(st.integers(0, 0xFFFF), st.integers(0, 0xFFFF),
                                 st.lists(st.integers(-32768, 32767), min_size=12, max_size=12),
                                 st.sampled_from([False, False, False, True])),
                       min_size=VECTOR_MIN + 6, max_size=VECTOR_MIN + 16)
"""Frame specs (counter, status, values, bad): ``bad`` frames go out with a wrong checksum (about one in four);
at least 30 frames, so that runs of them reach the vectorised check."""


def encode_specs(layout: Layout, specs: list) -> tuple[list[bytes], list[bytes]]:
    """The frames as sent (bad ones with a wrong checksum), and the valid ones."""
    sent = [encode_frame(layout, c, s, v[:layout.values]) for c, s, v, _ in specs]
    return ([flipped(f) if bad else f for f, (*_, bad) in zip(sent, specs, strict=True)],
            [f for f, (*_, bad) in zip(sent, specs, strict=True) if not bad])


def accepted(layout: Layout, frames: list) -> list[bytes]:
    """The frames a parser returned, encoded again (with their correct checksum)."""
    return [encode_frame(layout, int(f.counter[k]), int(f.status[k]), f.values[k].tolist())
            for f in frames for k in range(len(f))]


@pytest.mark.fuzz
@settings(max_examples=fuzz_examples(200), deadline=None, derandomize=True)
@given(layouts, frame_lists, st.lists(st.binary(max_size=40), min_size=VECTOR_MIN + 16, max_size=VECTOR_MIN + 16),
       st.integers(1, 50) | st.just(1 << 20))
def test_arbitrary_bytes_never_raise_and_only_valid_frames_come_out(layout: Layout, specs: list, gaps: list[bytes],
                                                                    chunk: int) -> None:
    sent, valid = encode_specs(layout, specs)
    gaps = [g if i % 3 == 0 else b"" for i, g in enumerate(gaps)]  # arbitrary bytes before every third frame
    # the zeros at the end complete whatever a cut header in the garbage waits for (it would hold back the rest)
    data = b"".join(g + f for g, f in zip(gaps, sent, strict=False)) + bytes(LONGEST)
    p = StreamParser(layout)
    got = accepted(layout, [p.feed(data[i:i + chunk])[0] for i in range(0, len(data), chunk)])
    for raw in got:
        assert raw in data  # a frame is accepted only as it stands in the input, checksum and all
    assert set(valid) <= set(got)  # and every valid frame is (garbage before a frame does not hide it)


clean_garbage = st.binary(max_size=20).map(lambda b: b.replace(b"\xaa", b"\x55"))
gap_lists = st.lists(clean_garbage | st.just(b""), min_size=VECTOR_MIN + 16, max_size=VECTOR_MIN + 16)


@pytest.mark.fuzz
@settings(max_examples=fuzz_examples(200), deadline=None, derandomize=True)
@given(layouts, frame_lists, gap_lists)
def test_every_frame_is_found_between_garbage(layout: Layout, specs: list, gaps: list[bytes]) -> None:
    sent, valid = encode_specs(layout, specs)
    data = b"".join(g + f for g, f in zip(gaps, sent, strict=False))
    p = StreamParser(layout)
    got = p.feed(data)[0]
    assert accepted(layout, [got]) == valid  # in order, and none of the frames with a wrong checksum
    assert got.values.tolist() == [v[:layout.values] for _, _, v, bad in specs if not bad]
    assert p.stats.bad_checksums >= len(sent) - len(valid)


@pytest.mark.fuzz
@settings(max_examples=fuzz_examples(200), deadline=None, derandomize=True)
@given(layouts, frame_lists, st.data())
def test_dropped_bytes_lose_at_most_the_frames_they_touch(layout: Layout, specs: list, data: st.DataObject) -> None:
    sent, valid = encode_specs(layout, specs)
    stream = bytearray(b"".join(sent))
    drops = sorted(set(data.draw(st.lists(st.integers(0, len(stream) - 1), max_size=3))), reverse=True)
    for d in drops:
        del stream[d]
    got = accepted(layout, [StreamParser(layout).feed(bytes(stream))[0]])
    assert all(a in valid for a in got)  # never a wrong frame, nor one with a wrong checksum
    assert len(got) >= len(valid) - 2 * len(drops)  # a cut frame, and at most the next one
