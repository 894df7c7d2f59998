"""Every device emulator at once, standalone (no simulator), and a config overlay that points at them.

    python -m gws.hal.emulators --config-out emulators.yaml     # Ctrl-C stops them
    gws-check --config emulators.yaml                            # in another terminal

The Robotiq 3F (kinematic model) serves Modbus TCP on 127.0.0.1 (``--port``, default 5020) or, with
``--rtu``, Modbus RTU on a pty; the OptoForce DAQs (three single-channel ones, or one 4-channel one with
``--quad``) stream noise around zero force on ptys linked at ``--daq-link``-a/-b/-c.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import yaml

from gws.hal.emulators import serve_until_stopped
from gws.hal.emulators.optoforce_pty import StreamingDaq, noise_daqs
from gws.hal.emulators.robotiq_model import Kinematic3F, KinematicSettings
from gws.hal.emulators.robotiq_server import RobotiqServer

SENSITIVITY = 400.0


def overlay(server: RobotiqServer, daqs: list[StreamingDaq]) -> dict:
    """The ``gripper:`` and ``sensors:`` sections for these emulators."""
    if server.link == "tcp":
        gripper = {"type": "robotiq_tcp", "host": server.host, "port": server.port, "unit": server.device_id}
    else:
        gripper = {"type": "robotiq_rtu", "port": server.serial_port, "slave": server.device_id}
    sensitivity = [[SENSITIVITY] * 3 for _ in range(3)]
    sensors = {"type": "optoforce", "ports": [d.port for d in daqs], "sensitivity": sensitivity}
    return {"gripper": gripper, "sensors": sensors}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m gws.hal.emulators", description=__doc__.split("\n\n")[0])
    ap.add_argument("--port", type=int, default=5020, help="Modbus TCP port on 127.0.0.1 (default 5020)")
    ap.add_argument("--rtu", action="store_true", help="the gripper on Modbus RTU (a pty) instead of TCP")
    ap.add_argument("--quad", action="store_true", help="one 4-channel DAQ instead of three 1-channel DAQs")
    ap.add_argument("--daq-link", default="/tmp/gws-daq", help="prefix of the DAQ pty links (default /tmp/gws-daq)")
    ap.add_argument("--noise", type=float, default=0.5, help="N, white noise per axis at 1 kHz")
    ap.add_argument("--config-out", type=Path, help="write the config overlay for these emulators here")
    args = ap.parse_args(argv)
    server = RobotiqServer(Kinematic3F(KinematicSettings()), link="rtu" if args.rtu else "tcp", port=args.port,
                           link_path=f"{args.daq_link}-3f" if args.rtu else None)
    try:
        server.start()
    except RuntimeError as e:
        print(f"emulators: {e}", file=sys.stderr)
        return 1
    channels, count = (4, 1) if args.quad else (1, 3)
    daqs = noise_daqs(channels, count, args.daq_link, SENSITIVITY, args.noise)
    print(f"robotiq 3F emulator: {server.address}", flush=True)
    for d in daqs:
        print(f"optoforce DAQ emulator: {d.port} (pty {d.pty.path})", flush=True)
    if args.config_out:
        args.config_out.write_text("# written by python -m gws.hal.emulators\n" + yaml.safe_dump(overlay(server, daqs)))
        print(f"config overlay: {args.config_out} (gws-check --config {args.config_out})", flush=True)
    return serve_until_stopped(*(d.close for d in daqs), server.stop)


if __name__ == "__main__":
    sys.exit(main())
