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
