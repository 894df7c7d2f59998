"""``gws-check``: connects to each configured real device and reports what it finds, without moving anything.

For the gripper (``robotiq_tcp``, ``robotiq_rtu``): the link, the decoded status and fault, the Modbus
round-trip time; with ``--activate`` also the activation sequence (the fingers move). For the sensors
(``optoforce``): the configuration handshake with every DAQ, their serial numbers, the sample rate
against the configured one, the noise and offset per finger and axis, frame statistics (bad checksums,
skipped bytes, status errors, overloads), and per finger whether the scan's push detector fits the noise
at rest (its std and lag-1 correlation along the finger's push axis): the alarm the detector would set, the
expected sweeping per false touch against the target (10 minutes) and the delay to a steady 0.2 N push
against 0.5 s; a misfit is a problem. Simulated types are skipped; real types of other sections are
skipped until they have a check. For the camera (``realsense``, ``openni2``): the device, its streams, one frame
with depth within the timeout, and the box floor's height through the configured camera-to-base transform. A
plugin's type (:mod:`gws.app.registry`) is connected and its ``self_check()`` run, if it has one.
``--list-types`` lists every type a section can name and where each comes from.

Each finding is one line on stdout. The first problem ends the check with one line on stderr naming the
device, its link and the reason, and exit status 1 (2 for a bad configuration or nothing to check).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from gws.app.config import Config, ConfigError, add_config_options, load_config
from gws.app.registry import ORIGINS, SHIPPED, load_plugins, type_listing
from gws.app.wiring import planned_arm
from gws.description.hand import PUSH_AXES
from gws.hal.builders import BuildContext, WallClock, builder_of, is_simulated
from gws.hal.errors import HalError
from gws.hal.optoforce.frames import FILTERS
from gws.hal.robotiq.codec import FaultClass
from gws.hal.types import FINGERS
from gws.skills import push_detector as pd

RTT_READS = 20
RATE_TOLERANCE = 0.1
"""The measured sample rate may differ from the configured one by this fraction."""
MAX_BAD_FRAMES = 0.05
"""Bad checksums per good frame above which the link counts as unreliable."""
CHECKED_SECTIONS = ("arm", "gripper", "sensors", "camera")
REST_SAMPLES = 280
"""Samples of the scan's rest reading (0.2 s at the hover and the 2.6 s descent at 100 Hz), for the fit."""


class CheckFailed(Exception):
    """The first problem: ``str()`` is the whole one-line reason."""


def _reason(e: HalError, where: str) -> str:
    """The error's text without the device name and link that the report's label already gives."""
    text = str(e)
    for prefix in (f"{e.device}: ", f"{where}: "):
        text = text.removeprefix(prefix)
    return text


def _disconnect_quietly(device: Any) -> None:
    """Disconnect after a check; a failure there is dropped: the problem that matters is already reported."""
    try:
        device.disconnect()
    except HalError:
        pass


def _say(status: str, text: str) -> None:
    print(f"  {status:<4}{text}", flush=True)


def _where(section: str, options: Any, device: Any) -> str:
    where = getattr(device, "where", "")
    if not where and hasattr(device, "ports"):
        where = ", ".join(p.link.port for p in device.ports)
    return f"{section} ({options.type}{', ' + where if where else ''})"


def check_arm(arm: Any, *, fail: Callable[[str], CheckFailed]) -> None:
    """The Fetch over rosbridge: connects (joint states, action server) and runs its self-check; nothing moves."""
    try:
        arm.connect()
        for what, ok, detail in arm.self_check():
            _say("ok" if ok else "FAIL", f"{what}: {detail}")
            if not ok:
                raise fail(f"{what}: {detail}")
    except HalError as e:
        raise fail(_reason(e, arm.where)) from e
    finally:
        _disconnect_quietly(arm)
        arm.close()


def check_gripper(gripper: Any, *, activate: bool, fail: Callable[[str], CheckFailed]) -> None:
    try:
        gripper.connect()
    except HalError as e:
        raise fail(_reason(e, gripper.where)) from e
    try:
        status = gripper.read_raw()
        _say("ok", f"connected; status {status.summary()}")
        info = status.fault_info
        if info.kind is not FaultClass.NONE:
            raise fail(f"the gripper reports {info.describe()}"
                       + ("; reset it (deactivate and activate)" if info.reset_required else ""))
        times = []
        for _ in range(RTT_READS):
            t0 = time.perf_counter()
            gripper.read_raw()
            times.append(time.perf_counter() - t0)
        _say("ok", f"Modbus round trip {1e3 * statistics.mean(times):.2f} ms mean, {1e3 * max(times):.2f} ms max "
                   f"({RTT_READS} status reads)")
        import pymodbus

        _say("--", f"versions: pymodbus {pymodbus.__version__}; the 3F has no firmware version register in its "
                   "Modbus map (docs/hardware.md#modbus-links)")
        if activate:
            t0 = time.monotonic()
            gripper.activate()
            _say("ok", f"activated in {time.monotonic() - t0:.2f} s; status {gripper.read_raw().summary()}")
        else:
            _say("--", "activation not tried (--activate runs it: the fingers move)")
    except HalError as e:
        raise fail(_reason(e, gripper.where)) from e
    finally:
        _disconnect_quietly(gripper)


def check_push_fit(values: np.ndarray, scan: Any, rate_hz: float) -> list[str]:
    """Says per finger whether the push detector's settings (``scan``) fit the noise of ``values`` (n, 3, 3),
    samples at rest; returns the fingers that do not fit."""
    push = np.einsum("nfk,fk->nf", values, np.asarray(PUSH_AXES, dtype=np.float64))
    noise = pd.rest_noise(push)
    fits = pd.fit(noise, drift=scan.push_drift, alarm=scan.push_alarm, false_touch_s=scan.push_false_touch_s,
                  rate_hz=rate_hz, rest_samples=REST_SAMPLES)
    bad = []
    for i, (f, ft) in enumerate(zip(FINGERS, fits, strict=True)):
        if not ft.ok:
            bad.append(f)
        _say("ok" if ft.ok else "FAIL",
             f"push detector {f}: noise {noise.std[i]:.3f} N, lag-1 correlation {noise.rho:.2f} ({len(push)} "
             f"samples): alarm {ft.alarm:.2f} N, a false touch per {ft.false_touch_s:,.0f} s of sweeping "
             f"(target >= {pd.FALSE_TOUCH_TARGET_S:.0f} s), {pd.PUSH_N} N push felt in {ft.delay_s:.2f} s "
             f"(target <= {pd.DELAY_TARGET_S} s)")
    return bad


def check_sensors(sensors: Any, *, seconds: float, fail: Callable[[str], CheckFailed], scan: Any = None) -> None:
    s = sensors.settings
    try:
        sensors.connect()
    except HalError as e:
        raise fail(_reason(e, "")) from e
    try:
        _say("ok", f"configuration accepted by {len(sensors.ports)} DAQ(s): speed {s.speed} = {sensors.rate_hz:g} "
                   f"samples/s, filter {s.filter} = {FILTERS.get(s.filter, '?')}")
        numbers = sensors.serial_numbers()
        _say("ok", "serial numbers: " + ", ".join(f"{port} {sn}" for port, sn in numbers.items()))
        sensors.read()
        t0 = time.monotonic()
        samples = []
        while time.monotonic() - t0 < seconds:
            time.sleep(0.05)
            samples += sensors.read()
        span = time.monotonic() - t0
        rate = len(samples) / span
        if abs(rate - sensors.rate_hz) > RATE_TOLERANCE * sensors.rate_hz:
            raise fail(f"{rate:.1f} samples/s over {span:.2f} s, expected {sensors.rate_hz:g}")
        _say("ok", f"rate {rate:.1f} samples/s over {span:.2f} s (configured {sensors.rate_hz:g})")
        values = np.stack([x.values.reshape(3, 4)[:, 1:] for x in samples])
        std, mean = values.std(axis=0), values.mean(axis=0)
        _say("ok", "noise std (N, Fx/Fy/Fz): " + "; ".join(
            f"{f} {'/'.join(f'{v:.3f}' for v in std[i])}" for i, f in enumerate(FINGERS)))
        _say("--", "offset (N, Fx/Fy/Fz): " + "; ".join(
            f"{f} {'/'.join(f'{v:.2f}' for v in mean[i])}" for i, f in enumerate(FINGERS)))
        misfit = check_push_fit(values, scan, sensors.rate_hz) if scan is not None and scan.push_alarm > 0 else []
        stats = sensors.stats()
        frames = sum(p["frames"] for p in stats["ports"].values())
        bad = sum(p["bad_checksums"] for p in stats["ports"].values())
        skipped = sum(p["skipped_bytes"] for p in stats["ports"].values())
        if frames and bad > MAX_BAD_FRAMES * frames:
            raise fail(f"{bad} bad checksums in {frames} frames: check the cable and the port settings")
        overloaded = [f for f, flags in zip(FINGERS, sensors.overloads(), strict=True) if any(flags)]
        _say("ok", f"frames {frames}, bad checksums {bad}, skipped bytes {skipped}, status errors "
                   f"{stats['error_frames']}, overload frames {stats['overload_frames']}"
                   + (f" (overloaded now: {', '.join(overloaded)})" if overloaded else ""))
        if misfit:
            raise fail(f"the push detector does not fit the noise at rest of finger {', '.join(misfit)}: lower "
                       "the noise (the DAQ filter) or change scan.push_drift / push_false_touch_s")
    except HalError as e:
        raise fail(_reason(e, "")) from e
    finally:
        _disconnect_quietly(sensors)


def check_plugin(device: Any, *, fail: Callable[[str], CheckFailed]) -> None:
    """A plugin's device: connects, runs its ``self_check()`` if it has one (``(what, ok, detail)`` per
    finding, as the Fetch's), and disconnects; nothing moves."""
    try:
        device.connect()
        _say("ok", "connected")
        if not hasattr(device, "self_check"):
            _say("--", "the type has no self_check(): connecting is all that is checked")
        for what, ok, detail in getattr(device, "self_check", list)():
            _say("ok" if ok else "FAIL", f"{what}: {detail}")
            if not ok:
                raise fail(f"{what}: {detail}")
    except HalError as e:
        raise fail(_reason(e, getattr(device, "where", ""))) from e
    finally:
        _disconnect_quietly(device)
        getattr(device, "close", lambda: None)()


def check_camera(camera: Any, *, fail: Callable[[str], CheckFailed]) -> None:
    """A real camera (the RealSense, an OpenNI2 device: :class:`gws.hal.camera_common.DepthCamera`): finds the
    camera, starts its streams and runs its ``self_check()`` (one frame with depth within ``timeout_s``, the box
    floor through the configured transform); nothing moves."""
    check_plugin(camera, fail=fail)


def run_checks(cfg: Config, *, seconds: float, activate: bool, only: str | None) -> int:
    """Checks every configured real device; returns how many were checked. Raises :class:`CheckFailed`."""
    ctx = BuildContext(config=cfg, clock=WallClock(), rng=np.random.default_rng(0), plan_arm=planned_arm)
    checked = 0
    for section in CHECKED_SECTIONS:
        if only and section != only:
            continue
        options = getattr(cfg, section)
        if is_simulated(options.type):
            print(f"{section}: {options.type} is simulated: skipped", flush=True)
            continue
        try:
            device = builder_of(options)(options, ctx)
        except (HalError, ValueError) as e:
            raise CheckFailed(f"{section} ({options.type}): {e}") from e
        if device is None:  # camera: {type: none}
            print(f"{section}: {options.type}: skipped", flush=True)
            continue
        label = _where(section, options, device)
        print(label, flush=True)

        def fail(reason: str, label: str = label) -> CheckFailed:
            return CheckFailed(f"{label}: {reason}")

        if ORIGINS.get((section, options.type)) != SHIPPED:
            check_plugin(device, fail=fail)
        elif section == "arm":
            check_arm(device, fail=fail)
        elif section == "gripper":
            check_gripper(device, activate=activate, fail=fail)
        elif section == "camera":
            check_camera(device, fail=fail)
        else:
            check_sensors(device, seconds=seconds, fail=fail, scan=cfg.scan)
        checked += 1
    return checked


def list_types() -> int:
    """``--list-types``: one line per type (section, type, origin), the plugins loaded first (a broken one
    is one warning line on stderr)."""
    load_plugins()
    rows = type_listing()
    width = max(len(section) for section, _, _ in rows)
    for section, name, origin in rows:
        print(f"{section:<{width}}  {name:<16}  {origin}", flush=True)
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="gws-check", description=__doc__.split("\n\n")[0])
    add_config_options(ap)
    ap.add_argument("--seconds", type=float, default=2.0,
                    help="how long to sample the sensors at rest (default 2 s)")
    ap.add_argument("--activate", action="store_true", help="also run the gripper's activation (it moves)")
    ap.add_argument("--only", choices=CHECKED_SECTIONS, help="check one device only")
    ap.add_argument("--list-types", action="store_true",
                    help="list every type each device section and policy decision can name, and where it comes "
                         "from (shipped, or a plugin's package), then exit")
    args = ap.parse_args(argv)
    if args.list_types:
        return list_types()
    try:
        cfg = load_config(args.config, overrides=args.set)
    except ConfigError as e:
        print(f"gws-check: {e}", file=sys.stderr)
        return 2
    print(f"gws-check: {cfg.source}", flush=True)
    try:
        checked = run_checks(cfg, seconds=args.seconds, activate=args.activate, only=args.only)
    except CheckFailed as e:
        print(f"gws-check: {e}", file=sys.stderr)
        return 1
    if not checked:
        print("gws-check: nothing to check: no real arm, gripper, sensors or camera type in the configuration",
              file=sys.stderr)
        return 2
    print(f"gws-check: all checks passed ({checked} device{'s' if checked > 1 else ''})", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
