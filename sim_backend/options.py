"""The options of the simulated devices: what a config's ``type: sim...`` sections may say, without the simulator.

The schema (:mod:`gws.app.config`) knows every shipped device type, the simulated ones too, so a config that
names one is checked like any other. Those option dataclasses live here, apart from the backends they configure
(each names its builder in ``BACKEND``, imported only when a simulated robot is built), so that loading a
config, on a real robot too, imports neither pybullet nor any of the simulator: this module needs only the
configuration layer and the real devices' option classes, whose defaults and ranges the emulated devices share.
The backends import their options from here.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from gws.config import spec, spec_of
from gws.hal.fetch.options import FetchArmOptions
from gws.hal.optoforce.options import OptoForceConfig
from gws.hal.robotiq.options import RobotiqDriverOptions

# --- the arms' own contact sense (gws.sim_backend.effort) ----------------------------------------------------
EFFORT_RATE_HZ = 100.0
"""Hz: the Fetch publishes ``/joint_states`` at about 100 Hz, and the real guard checks each message."""
EFFORT_FLOOR = 15.0
"""N: the real Fetch's floor of guarded-move limits (``FetchRosbridgeConfig.min_force_limit``)."""
EFFORT_NOISE_STD = 2.0
"""N per axis. No published figure for the Fetch's effort-based force noise was found; derived from the floor:
a move is checked at 100 Hz against one noisy baseline sample, so the change has ``sqrt(2) * 2 = 2.8`` N per
axis, and a 15 N floor is 5.3 of those: a 3-D Gaussian passes that on about 4e-6 of the samples, one false stop
in some 40 minutes of guarded motion, which is what "a floor set so false stops are rare" means. A 3 N noise
would stop every few seconds (the floor 3.5 sigma), a 1 N noise would have allowed a floor of 7-8 N."""
EFFORT_LATENCY_S = 0.04
"""s from the effort sample to the arm stopping: up to 10 ms of sample age at 100 Hz, the rosbridge websocket
both ways (the joint state in, the cancel out: a few ms each on a local network, more under load), the action
server and the trajectory controller's stop: some tens of ms."""


_OPTIONS = {
    "effort_noise_std": (EFFORT_NOISE_STD, 0.0, 50.0, "N per axis, white noise of the effort-based force estimate"),
    "effort_rate_hz": (EFFORT_RATE_HZ, 1.0, 1000.0, "samples of the estimate per second"),
    "effort_latency_s": (EFFORT_LATENCY_S, 0.0, 0.5, "s from a sample to the stop it triggers (joint states, guard, "
                                                      "cancel)"),
    "min_force_limit": (EFFORT_FLOOR, 0.0, 500.0, "N, floor of guarded-move limits (effort noise)"),
}


def effort_option(key: str):  # noqa: ANN201 - a dataclass field
    """The config field of one effort option (``effort_noise_std``, ``effort_rate_hz``, ``effort_latency_s``,
    ``min_force_limit``), its default, range and doc written once for every simulated arm's options."""
    default, lo, hi, doc = _OPTIONS[key]
    return spec(default, lo=lo, hi=hi, doc=doc)


PAD_STIFFNESS = 2.5e4
"""N/m of a pad's contact: the OptoForce silicone dome standing in for the fingertip sensor. The 3-axis
domes deflect on the order of a millimetre over their 10-40 N normal ranges (2.5e4 N/m: 1.6 mm at 40 N, as
seen per contact point; a flat pad contact has up to 4 points in Bullet, about 1e5 N/m in all). Against a
rigid part (1e6 N/m) the series stiffness is 2.4e4, against a plush (5e2) 4.9e2: the dome sets what a
stiff part feels like and the material what a soft one does."""
PAD_DAMPING = 10.0
"""N s/m of a pad's contact: silicone's loss factor (~0.1-0.3) on the dome's stiffness and a phalanx's
0.1 kg share of the finger (0.2 sqrt(2.5e4 x 0.1) = 10). Bullet adds the two bodies' damping; the
materials add 0.6-7."""
PAD_STIFFNESS_RANGE = (2e3, 1e6)
"""N/m a fingertip sensor's contact may have: from a soft gel skin (2e3: 5 mm at 10 N, as optical gel tips
deflect) to a rigid strain-gauge tip (1e6, as rigid as a metal part's contact)."""
PAD_DAMPING_RANGE = (0.0, 200.0)
"""N s/m: c = 2 zeta sqrt(k m) with zeta <= 0.3 on the stiffest pad and a phalanx's 0.1 kg (as the materials'
range)."""


@dataclass(frozen=True)
class EffortOptions:
    """The keys every simulated arm has for its own contact sense, as the real Fetch's (an effort-based estimate
    of the force on the hand, :mod:`gws.sim_backend.effort`); each simulated arm's options extend it."""

    effort_noise_std: float = effort_option("effort_noise_std")
    effort_rate_hz: float = effort_option("effort_rate_hz")
    effort_latency_s: float = effort_option("effort_latency_s")
    min_force_limit: float = effort_option("min_force_limit")


@dataclass(frozen=True)
class SimGripperConfig:
    BACKEND: ClassVar[str] = "gws.sim_backend.gripper:build_gripper"
    type: str = "sim"
    activation_s: float = spec(0.2, lo=0.0, hi=10.0, doc="time the activation takes")
    mode_change_s: float = spec(0.3, lo=0.0, hi=10.0, doc="time a mode change takes")
    pad_stiffness: float = spec(PAD_STIFFNESS, lo=PAD_STIFFNESS_RANGE[0], hi=PAD_STIFFNESS_RANGE[1],
                                doc="N/m of a fingertip pad's contact (the sensor's dome; the default the OptoForce's)")
    pad_damping: float = spec(PAD_DAMPING, lo=PAD_DAMPING_RANGE[0], hi=PAD_DAMPING_RANGE[1],
                              doc="N s/m of a fingertip pad's contact")


@dataclass(frozen=True)
class SimSensorsConfig:
    """Fingertip sensors from the pad contact forces plus a sensor model."""

    BACKEND: ClassVar[str] = "gws.sim_backend.tactile:build_sensors"
    type: str = "sim"
    rate_hz: float = spec(100.0, lo=1.0, hi=1000.0)
    noise_std: float = spec(0.2, lo=0.0, hi=10.0, doc="N, Gaussian white noise per axis")
    bias_std: float = spec(0.05, lo=0.0, hi=10.0, doc="N, per-axis offset drawn once per connect")
    quantization: float = spec(0.01, lo=0.0, hi=1.0, doc="N per count; 0 disables")
    lowpass_hz: float = spec(30.0, lo=0.0, hi=500.0, doc="first-order low-pass cut-off; 0 disables")


@dataclass(frozen=True)
class SimCameraConfig:
    """A head-mounted RGB-D camera looking down at the box."""

    BACKEND: ClassVar[str] = "gws.sim_backend.camera:build_camera"
    type: str = "sim"
    width: int = spec(160, lo=8, hi=4096)
    height: int = spec(120, lo=8, hi=4096)
    fov_deg: float = spec(55.0, lo=5.0, hi=150.0, doc="vertical field of view")
    eye: list[float] = spec([0.15, 0.0, 1.45], length=3, doc="camera position (Fetch head, roughly)")
    target: list[float] = spec([0.70, 0.0, 0.72], length=3, doc="point the camera looks at")
    near: float = spec(0.05, lo=0.001, hi=10.0)
    far: float = spec(3.0, lo=0.01, hi=100.0)


@dataclass(frozen=True)
class SimWristArmConfig(EffortOptions):
    """A kinematic wrist (the gripper's palm driven by a constraint); it never enters the table or walls."""

    BACKEND: ClassVar[str] = "gws.sim_backend.wrist:build_wrist"
    type: str = "sim_wrist"
    speed: float = spec(0.25, lo=0.001, hi=2.0, doc="default Cartesian speed, m/s")
    transit_height: float = spec(0.12, lo=0.02, hi=0.5, doc="m above the table for moves over the walls")
    max_force: float = spec(400.0, lo=1.0, hi=5000.0, doc="N the wrist constraint may exert")


@dataclass(frozen=True)
class SimFetchArmConfig(FetchArmOptions, EffortOptions):
    """The simulated Fetch arm: our Fetch model beside the table carrying the 3F, moving by IK and OMPL-planned
    joint trajectories within its joint velocity limits (slower than sim_wrist, which teleports transits)."""

    BACKEND: ClassVar[str] = "gws.sim_backend.fetch_arm:build_fetch_arm"
    type: str = "sim_fetch"
    start: str = spec("tuck", choices=("tuck", "home"), doc="arm posture at start: tucked, or over the box")
    max_force: float = spec(400.0, lo=1.0, hi=5000.0, doc="N the mount constraint may exert on the 3F body")


@dataclass(frozen=True)
class SimRobotiqConfig(RobotiqDriverOptions):
    """The simulated 3F served by the Modbus emulator and driven by the real driver (times are simulated)."""

    BACKEND: ClassVar[str] = "gws.sim_backend.emulated_devices:build_sim_robotiq"
    type: str = "sim_robotiq"
    link: str = spec("tcp", choices=("tcp", "rtu"), doc="Modbus TCP on 127.0.0.1, or Modbus RTU on a pty")
    activation_s: float = spec(0.2, lo=0.0, hi=10.0, doc="time the simulated activation takes")
    mode_change_s: float = spec(0.3, lo=0.0, hi=10.0, doc="time a simulated mode change takes")
    # the emulated links answer from this process: shorter waits than a real 3F needs (the ranges are the real one's)
    timeout_s: float = spec_of(RobotiqDriverOptions, "timeout_s", default=0.5, doc="per request (wall clock)")
    activation_timeout_s: float = spec_of(RobotiqDriverOptions, "activation_timeout_s", default=5.0)
    mode_change_timeout_s: float = spec_of(RobotiqDriverOptions, "mode_change_timeout_s", default=5.0)
    ack_timeout_s: float = spec_of(RobotiqDriverOptions, "ack_timeout_s", default=0.5)


@dataclass(frozen=True)
class SimOptoForceConfig:
    """Simulated fingertip forces sampled at 1 kHz, sent as DAQ frames on ptys, read by the real driver. The
    driver's keys are :class:`~gws.hal.optoforce.options.OptoForceConfig`'s (:func:`~gws.config.spec_of`: each
    default and range written once, there), but for the sensitivity: the emulated sensors' 400 counts/N."""

    BACKEND: ClassVar[str] = "gws.sim_backend.emulated_devices:build_sim_optoforce"
    type: str = "sim_optoforce"
    layout: str = spec("single", choices=("single", "quad"), doc="3 single-channel DAQs, or one 4-channel DAQ")
    channels: list[int] = spec_of(OptoForceConfig, "channels", doc="quad: the channels of fingers A, B, C")
    sensitivity: list[list[float]] = spec_of(OptoForceConfig, "sensitivity", default=[[400.0, 400.0, 400.0]] * 3,
                                             doc="counts/N per finger and axis (emulator and driver alike)")
    speed: int = spec_of(OptoForceConfig, "speed")
    filter: int = spec_of(OptoForceConfig, "filter", doc="the emulated DAQ's low-pass (first order) at 1 kHz")
    zero_on_connect: bool = spec_of(OptoForceConfig, "zero_on_connect")
    read_timeout_s: float = spec_of(OptoForceConfig, "read_timeout_s")
    dead_timeout_s: float = spec_of(OptoForceConfig, "dead_timeout_s", doc="simulated seconds")
    config_timeout_s: float = spec_of(OptoForceConfig, "config_timeout_s", doc="simulated seconds")
    overload_timeout_s: float = spec_of(OptoForceConfig, "overload_timeout_s", doc="simulated seconds")
    noise_std: float = spec(0.9, lo=0.0, hi=10.0, doc="N per axis at 1 kHz: about 0.2 N after the 15 Hz filter")
    bias_std: float = spec(0.05, lo=0.0, hi=10.0, doc="N, per-axis offset drawn once")
