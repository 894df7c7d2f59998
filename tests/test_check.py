"""gws-check against running emulators (passes), a stopped one and an unplugged DAQ (fails with one line)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from gws.app.check import main
from gws.hal.emulators.__main__ import overlay
from gws.hal.emulators.optoforce_pty import DaqEmulator, StreamingDaq, noise_source
from gws.hal.emulators.robotiq_model import Kinematic3F, KinematicSettings
from gws.hal.emulators.robotiq_server import RobotiqServer


@pytest.fixture
def emulators(tmp_path: Path):
    server = RobotiqServer(Kinematic3F(KinematicSettings(activation_s=0.05))).start()
    daqs = [StreamingDaq(DaqEmulator(1, serial=f"EMU0000{i}"), noise_source(1, 0.3, np.random.default_rng(i))).start()
            for i in range(3)]
    path = tmp_path / "emulators.yaml"
    path.write_text(yaml.safe_dump(overlay(server, daqs)))
    yield path, server, daqs
    for d in daqs:
        d.close()
    server.stop()


def test_check_passes_against_running_emulators(emulators, capsys) -> None:
    path, server, _ = emulators
    assert main(["--config", str(path), "--seconds", "0.3", "--activate"]) == 0
    out = capsys.readouterr()
    assert out.err == ""
    assert f"gripper (robotiq_tcp, Modbus TCP 127.0.0.1:{server.port} unit 2)" in out.out
    assert "Modbus round trip" in out.out and "activated in" in out.out
    assert "serial numbers:" in out.out and "EMU00001" in out.out
    assert "rate 10" in out.out or "rate 9" in out.out  # ~100 samples/s
    assert "noise std" in out.out and "all checks passed (2 devices)" in out.out


def test_check_fails_with_one_line_against_a_stopped_emulator(emulators, capsys) -> None:
    path, server, _ = emulators
    port = server.port
    server.stop()
    assert main(["--config", str(path)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert err[0].startswith(f"gws-check: gripper (robotiq_tcp, Modbus TCP 127.0.0.1:{port} unit 2): cannot connect")
    assert "refused" in err[0]


def test_check_fails_on_an_unplugged_daq(emulators, capsys) -> None:
    path, _, daqs = emulators
    daqs[2].unplug()
    assert main(["--config", str(path), "--only", "sensors"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "sensors (optoforce" in err[0] and "no such device" in err[0]


def test_check_reports_a_gripper_fault(emulators, capsys) -> None:
    path, server, _ = emulators
    server.registers.inject_fault(0x0E)
    assert main(["--config", str(path), "--only", "gripper"]) == 1
    assert "fault 0x0E (major" in capsys.readouterr().err


def test_nothing_to_check_and_a_bad_config(tmp_path: Path, capsys) -> None:
    assert main([]) == 2  # the default config is all simulated
    assert "nothing to check" in capsys.readouterr().err
    bad = tmp_path / "bad.yaml"
    bad.write_text("gripper:\n  type: robotiq_tcp\n  port: 99999\n")
    assert main(["--config", str(bad)]) == 2
    assert "gripper.port = 99999 is out of range" in capsys.readouterr().err


def test_check_says_per_finger_whether_the_push_detector_fits_the_noise(emulators, capsys) -> None:
    """0.3 N of white noise at 1 kHz through the DAQ's 15 Hz filter: 0.07 N at 100 Hz, correlated: it fits."""
    path, _, _ = emulators
    assert main(["--config", str(path), "--seconds", "0.5", "--only", "sensors"]) == 0
    lines = [x for x in capsys.readouterr().out.splitlines() if "push detector" in x]
    assert [x.split("push detector ")[1][0] for x in lines] == ["A", "B", "C"]
    for x in lines:
        assert x.strip().startswith("ok")
        assert 0.2 < float(x.split("lag-1 correlation ")[1].split()[0]) < 0.6  # the filter's 0.39
        assert "alarm 2.00 N" in x and "(target >= 600 s)" in x and "(target <= 0.5 s)" in x


def test_check_fails_when_the_noise_is_too_large_for_the_push_detector(tmp_path: Path, capsys) -> None:
    """3 N at 1 kHz (0.65 N after the filter): the alarm that holds the false touches delays a 0.2 N push."""
    daqs = [StreamingDaq(DaqEmulator(1, serial=f"EMU0000{i}"), noise_source(1, 3.0, np.random.default_rng(i))).start()
            for i in range(3)]
    try:
        path = tmp_path / "noisy.yaml"
        sensors = {"type": "optoforce", "ports": [d.port for d in daqs], "sensitivity": [[400.0] * 3] * 3}
        path.write_text(yaml.safe_dump({"sensors": sensors}))
        assert main(["--config", str(path), "--seconds", "0.5", "--only", "sensors"]) == 1
    finally:
        for d in daqs:
            d.close()
    out = capsys.readouterr()
    assert sum("FAIL" in x and "push detector" in x for x in out.out.splitlines()) == 3
    err = out.err.strip().splitlines()
    assert len(err) == 1 and "the push detector does not fit the noise at rest of finger A, B, C" in err[0]
