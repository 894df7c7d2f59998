"""The OptoForce driver on real ptys against the DAQ emulator: the configuration handshake, counts to newtons,
timestamps, resynchronisation, the status word, a dead and an unplugged sensor, and the reader thread."""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import pytest

from gws.hal.builders import WallClock
from gws.hal.emulators.optoforce_pty import DaqEmulator, PtyDaq, StreamingDaq
from gws.hal.emulators.pty import RawPty
from gws.hal.errors import DeviceConnectionError, DeviceFault, DeviceTimeout, NotConnected
from gws.hal.optoforce.device import OptoForceSensors, make_sensors
from gws.hal.optoforce.frames import ZERO_CLEAR, ZERO_SET, DaqConfig, encode_status
from gws.hal.optoforce.options import OptoForceConfig, SensorSettings, check_settings
from gws.hal.optoforce.timing import CounterClock
from gws.hal.protocols import TactileSensors
from gws.sim_backend.options import SimOptoForceConfig

SENS = ((400.0, 200.0, 100.0), (400.0, 400.0, 400.0), (50.0, -50.0, 80.0))
EMULATED = ((400.0,) * 3,) * 3
"""The counts/N that a DaqEmulator reports unless told otherwise."""


class PumpClock:
    """Simulated time that drives the emulators as the world's post-step does: each sleep answers the host
    and takes every 1 kHz sample due, so nothing depends on wall-clock scheduling."""

    def __init__(self, daqs: list[PtyDaq], forces) -> None:  # noqa: ANN001 - forces(t) -> (fingers, 3) N
        self.daqs = daqs
        self.forces = forces
        self.t = 0.0
        self.k = 0
        self.muted: set[int] = set()
        self.channels = [0, 1, 2]

    def now(self) -> float:
        return self.t

    def sleep(self, dt: float) -> None:
        self.t += dt
        for d in self.daqs:
            d.pump()
        while self.k < int(self.t * 1000 + 1e-9):
            self.k += 1
            f = np.asarray(self.forces(self.k / 1000.0), dtype=np.float64)
            if len(self.daqs) == 3:
                for i, d in enumerate(self.daqs):
                    if i not in self.muted:
                        d.emit(d.emulator.sample(f[i:i + 1]))
            elif self.daqs:
                quad = np.zeros((4, 3))
                quad[self.channels] = f
                self.daqs[0].emit(self.daqs[0].emulator.sample(quad))


def constant(f: np.ndarray):  # noqa: ANN201
    return lambda t: f


FORCES = np.array([[1.0, -2.0, 3.0], [0.5, 0.25, -4.0], [2.0, 2.0, 2.0]])


@pytest.fixture
def single():
    daqs = [PtyDaq(DaqEmulator(1, np.asarray(SENS[i])[None, :], serial=f"SN{i}")) for i in range(3)]
    clock = PumpClock(daqs, constant(FORCES))
    s = make_sensors([d.port for d in daqs], SensorSettings(speed=10, filter=0, sensitivity=SENS,
                                                            zero_on_connect=False), clock)
    yield s, daqs, clock
    s.disconnect()
    for d in daqs:
        d.close()


@pytest.fixture
def quad():
    daqs = [PtyDaq(DaqEmulator(4, np.array([SENS[2], SENS[0], (1.0, 1.0, 1.0), SENS[1]]), missing_channels=(3,)))]
    clock = PumpClock(daqs, constant(FORCES))
    clock.channels = [1, 3, 0]  # fingers A, B, C on channels 2, 4, 1; channel 3 reports "not detected"
    s = make_sensors([daqs[0].port], SensorSettings(speed=1, filter=0, sensitivity=SENS, channels=(2, 4, 1),
                                                    zero_on_connect=False), clock)
    yield s, daqs, clock
    s.disconnect()
    daqs[0].close()


def test_three_single_channel_daqs_give_newtons_on_an_even_clock(single) -> None:
    s, daqs, clock = single
    assert isinstance(s, TactileSensors)
    with pytest.raises(NotConnected):
        s.read()
    s.connect()
    assert [d.emulator.configs for d in daqs] == [[DaqConfig(10, 0, ZERO_CLEAR)]] * 3
    assert s.rate_hz == 100.0
    s.read()
    clock.sleep(0.5)
    samples = s.read()
    assert abs(len(samples) - 50) <= 1
    t = np.array([x.t for x in samples])
    np.testing.assert_allclose(np.diff(t), 0.01, atol=1e-9)
    assert clock.now() - 0.011 <= t[-1] <= clock.now() + 0.011
    v = samples[-1].values.reshape(3, 4)
    np.testing.assert_allclose(v[:, 1:], FORCES, atol=0.02)  # quantised by 1/sensitivity
    np.testing.assert_allclose(v[:, 0], np.linalg.norm(v[:, 1:], axis=1), atol=1e-5)
    assert samples[-1].values.dtype == np.float32 and s.read() == []
    assert s.latest() is samples[-1]
    assert s.serial_numbers() == {f"{d.port} (finger {'ABC'[i]})": f"SN{i}" for i, d in enumerate(daqs)}


def test_a_four_channel_daq_maps_its_channels_and_ignores_an_unused_one(quad) -> None:
    s, daqs, clock = quad
    s.connect()
    assert s.rate_hz == 1000.0
    s.read()
    clock.sleep(0.1)
    samples = s.read()
    assert abs(len(samples) - 100) <= 1 and np.diff([x.t for x in samples]).max() == pytest.approx(0.001)
    np.testing.assert_allclose(samples[-1].values.reshape(3, 4)[:, 1:], FORCES, atol=0.03)
    assert s.stats()["error_frames"] == 0  # "sensor #3 not detected" concerns a channel nobody uses


def test_zero_on_connect_clears_then_sets_and_tare_zeroes_on_the_host() -> None:
    daqs = [PtyDaq(DaqEmulator(1)) for _ in range(3)]
    clock = PumpClock(daqs, constant(FORCES))
    s = make_sensors([d.port for d in daqs], SensorSettings(speed=10, filter=0, sensitivity=EMULATED), clock)
    try:
        clock.sleep(0.05)  # the DAQs have been measuring before the driver connects
        s.connect()
        assert daqs[0].emulator.configs == [DaqConfig(10, 0, ZERO_CLEAR), DaqConfig(10, 0, ZERO_SET)]
        clock.sleep(0.1)
        np.testing.assert_allclose(s.latest().values, 0.0, atol=0.01)  # the DAQs took the load as zero
        clock.forces = constant(FORCES * 2)
        clock.sleep(0.1)
        assert s.latest().values[1] == pytest.approx(1.0, abs=0.01)  # A's Fx: 2 - 1 N
        s.tare()
        clock.sleep(0.05)
        np.testing.assert_allclose(s.latest().values, 0.0, atol=0.01)
    finally:
        s.disconnect()
        for d in daqs:
            d.close()


def test_corrupted_and_cut_frames_are_skipped_and_the_stream_goes_on(single) -> None:
    s, daqs, clock = single
    s.connect()
    daqs[0].emulator.corrupt(5)
    daqs[1].emulator.drop_bytes(7)
    daqs[2].emulator.garbage(b"\x00\xaa\x07\x08\x99" * 3)
    s.read()
    clock.sleep(1.0)
    samples = s.read()
    # finger A's DAQ sets the pace: each of its lost frames (every 5th) is a lost 10 ms sample. Count the
    # gaps inside the span the samples cover: where the span starts depends on how far the reader thread had
    # got when the first read() returned (wall-clock scheduling), which made a plain count flaky (81 > 80).
    slots = [round(smp.t * 100) for smp in samples]
    assert slots == sorted(set(slots)) and len(samples) >= 76
    span = slots[-1] - slots[0] + 1
    assert abs((span - len(samples)) - span / 5) <= 2
    np.testing.assert_allclose(samples[-1].values.reshape(3, 4)[:, 1:], FORCES, atol=0.02)
    ports = s.stats()["ports"]
    a, b, c = (ports[f"{d.port} (finger {f})"] for d, f in zip(daqs, "ABC", strict=True))
    assert a["bad_checksums"] >= 18 and b["bad_checksums"] >= 12 and c["skipped_bytes"] >= 15


def test_overload_flags_are_reported_not_raised(single) -> None:
    s, daqs, clock = single
    s.connect()
    daqs[1].emulator.overload(1, (False, False, True))
    clock.sleep(0.05)
    s.read()
    assert s.overloads() == [(False, False, False), (False, False, True), (False, False, False)]
    daqs[1].emulator.overload(None)
    clock.sleep(0.05)
    s.read()
    assert not any(any(f) for f in s.overloads()) and s.stats()["overload_frames"] >= 4


def test_a_status_error_raises_only_when_it_persists(single) -> None:
    s, daqs, clock = single
    s.connect()
    daqs[2].emulator.set_status(encode_status(daq_error=2), frames=1)
    clock.sleep(0.1)
    assert len(s.read()) >= 8  # one bad frame is dropped quietly
    daqs[2].emulator.set_status(encode_status(sensor_error=2, sensor=1))
    clock.sleep(0.1)
    with pytest.raises(DeviceFault, match=r"finger C\): sensor failure \(sensor #1\) \(status word 0x0801") as info:
        s.read()
    assert info.value.code == 0x0801


def test_a_silent_daq_trips_the_dead_sensor_timeout_on_the_robot_clock(single) -> None:
    s, daqs, clock = single
    s.settings = SensorSettings(**{**vars(s.settings), "dead_timeout_s": 0.2})
    s.connect()
    clock.muted = {1}
    clock.sleep(0.15)
    s.read()  # 0.15 s of silence from B: not yet
    clock.sleep(0.1)
    with pytest.raises(DeviceTimeout, match=r"finger B\): no data frame for 0\.2\d s"):
        s.read()


def test_no_reply_to_the_configuration_is_a_timeout_naming_the_port() -> None:
    pty = RawPty()
    clock = PumpClock([], constant(FORCES))
    s = make_sensors([pty.name], SensorSettings(sensitivity=EMULATED, config_timeout_s=0.05), clock)
    try:
        with pytest.raises(DeviceTimeout, match=rf"{pty.name} \(finger A/B/C\): no reply to the configuration"):
            s.connect()
        assert not s.is_connected
    finally:
        pty.close()


def test_a_rejected_configuration_is_a_fault(single) -> None:
    s, daqs, clock = single
    s.settings = SensorSettings(**{**vars(s.settings), "speed": 5})
    with pytest.raises(DeviceFault, match="rejected the configuration frame .* code 2"):
        s.connect()


def test_unplugging_a_daq_mid_stream_is_a_connection_error_naming_it() -> None:
    daqs = [StreamingDaq(DaqEmulator(1)).start() for _ in range(3)]
    s = make_sensors([d.port for d in daqs], SensorSettings(speed=1, sensitivity=EMULATED, zero_on_connect=False),
                     WallClock())
    try:
        s.connect()
        time.sleep(0.05)
        first = s.read()
        assert len(first) > 20
        daqs[1].unplug()
        t0 = time.monotonic()
        with pytest.raises(DeviceConnectionError, match=rf"{daqs[1].port} \(finger B\): disconnected"):
            while time.monotonic() - t0 < 2.0:
                s.read()
                time.sleep(0.005)
        assert time.monotonic() - t0 < 0.5
    finally:
        s.disconnect()
        for d in daqs:
            d.close()


def test_the_reader_thread_buffers_without_being_asked() -> None:
    daqs = [StreamingDaq(DaqEmulator(4))]
    daqs[0].start()
    s = make_sensors([daqs[0].port], SensorSettings(speed=1, sensitivity=EMULATED, zero_on_connect=False),
                     WallClock())
    try:
        s.connect()
        port = s.ports[0]
        before = port.frames
        time.sleep(0.15)
        assert port.frames - before > 50  # the thread read them; nobody called read()
        samples = s.read()
        rate = (len(samples) - 1) / (samples[-1].t - samples[0].t)
        assert rate == pytest.approx(1000.0, rel=0.01)
    finally:
        s.disconnect()
        daqs[0].close()


def test_counter_clock_unwraps_and_reanchors() -> None:
    c = CounterClock()
    t1 = c.stamp(np.array([65530, 65535, 4], dtype=np.uint16), arrival=10.0)
    np.testing.assert_allclose(np.diff(t1), [0.005, 0.005])
    assert t1[-1] == pytest.approx(10.0)
    t2 = c.stamp(np.array([14], dtype=np.uint16), arrival=10.0215)  # 1.5 ms late: the offset stays
    assert t2[0] == pytest.approx(10.01) and c.corrections == 0
    t3 = c.stamp(np.array([24], dtype=np.uint16), arrival=10.005)  # 15 ms "before it was taken": re-anchor
    assert t3[0] == pytest.approx(10.005) and c.corrections == 1
    t4 = c.stamp(np.array([30000], dtype=np.uint16), arrival=50.0)  # a gap of ~30 s: start again
    assert t4[0] == pytest.approx(50.0)
    slow = CounterClock()  # a DAQ whose clock runs slow: every frame 20 ms later than the envelope
    slow.stamp(np.array([0], dtype=np.uint16), arrival=0.0)
    for k in range(1, 1200):
        t = slow.stamp(np.array([(10 * k) & 0xFFFF], dtype=np.uint16), arrival=0.01 * k + 0.02)
    assert t[0] == pytest.approx(0.01 * 1199 + 0.02) and slow.corrections == 1  # moved forward once, after 10 s


def test_settings_that_the_schema_cannot_check_are_named() -> None:
    ok = SensorSettings(sensitivity=SENS)
    check_settings(["a", "b", "c"], ok, "mine.yaml")
    with pytest.raises(ValueError, match=r"mine\.yaml: sensors\.ports = \['a', 'b'\] has the wrong length"):
        check_settings(["a", "b"], ok, "mine.yaml")
    with pytest.raises(ValueError, match=r"sensors\.sensitivity\[1\]\[2\] = 0\.0 is not allowed: .*sensitivity report"):
        check_settings(["a"], SensorSettings(sensitivity=((1, 1, 1), (1, 1, 0.0), (1, 1, 1))), "")
    with pytest.raises(ValueError, match=r"sensors\.speed = 7 is not allowed: expected one of 1, 3, 10, 33, 100"):
        check_settings(["a"], SensorSettings(speed=7, sensitivity=SENS), "")
    with pytest.raises(ValueError, match="expected 3 .* or 1"):
        OptoForceSensors([], WallClock(), ok)


def test_the_driver_settings_default_to_the_options_and_the_emulated_type_agrees() -> None:
    """Each default exists once (hal/optoforce/options.py): the settings take the options', and the sensitivity,
    which must come from the sensor's report, has none (the options' zeros are refused)."""
    options = OptoForceConfig()
    from_options = SensorSettings.from_options(options)
    for f in dataclasses.fields(SensorSettings):
        if f.name == "sensitivity":
            assert f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
        else:
            assert getattr(SensorSettings(sensitivity=SENS), f.name) == getattr(from_options, f.name), f.name
    with pytest.raises(ValueError, match=r"sensors\.sensitivity\[0\]\[0\] = 0\.0 is not allowed"):
        check_settings(options.ports, from_options, "")
    emulated = SensorSettings.from_options(SimOptoForceConfig())  # the emulator's sensors: 400 counts/N
    assert emulated == SensorSettings(sensitivity=EMULATED)
