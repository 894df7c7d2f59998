"""The typed configuration schema and its loader.

``config.yaml`` (shipped inside the package) holds every default. ``--config FILE`` names a file that is
laid over it: a user writes only what changes. Every key is checked against the schema below; an unknown
key, a wrong type or an out-of-range value raises :class:`ConfigError` with one line naming the file, the
key, the value and what is allowed.

Device sections (``arm``, ``gripper``, ``sensors``, ``camera``) carry a ``type:``; each type has its own
dataclass in :data:`DEVICE_TYPES`, which the real-hardware backends extend with
:func:`register_device_type`; the dataclass's ``BACKEND = "module:function"`` names the builder that makes
the device from it (:mod:`gws.hal.builders`).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import yaml

DEFAULT_CONFIG = Path(__file__).resolve().parent.parent / "config.yaml"


class ConfigError(ValueError):
    """A configuration file is missing, unreadable, or breaks the schema."""

    def __init__(self, file: str | Path, key: str, value: Any, expected: str, problem: str = "") -> None:
        self.file, self.key, self.value, self.expected = str(file), key, value, expected
        what = f" {problem}" if problem else ""
        where = f"{key} = {value!r}" if key else repr(value)
        super().__init__(f"{self.file}: {where}{what}: expected {expected}")


def spec(default: Any = dataclasses.MISSING, *, lo: float | None = None, hi: float | None = None,
         choices: tuple[str, ...] | None = None, length: int | None = None, doc: str = "") -> Any:
    """A schema field: its default, the allowed range or choices, a fixed list length, a description."""
    meta = {"lo": lo, "hi": hi, "choices": choices, "length": length, "doc": doc}
    if isinstance(default, list):
        return field(default_factory=functools.partial(list, default), metadata=meta)
    return field(default=default, metadata=meta)


# --- sections ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class PhysicsConfig:
    """Fixed for the whole project: outcomes move with these (FEASIBILITY.md section 1)."""

    timestep_hz: int = spec(240, lo=60, hi=2000, doc="physics steps per simulated second")
    solver_iterations: int = spec(50, lo=1, hi=1000, doc="pybullet numSolverIterations")
    gravity: float = spec(-9.81, lo=-20.0, hi=0.0, doc="m/s^2 along z")


@dataclass(frozen=True)
class WorkspaceConfig:
    """The packaging box on the table, in the robot/world frame (metres)."""

    center: list[float] = spec([0.70, 0.0], length=2, doc="x, y of the box centre")
    size: list[float] = spec([0.40, 0.30], length=2, lo=0.05, hi=2.0, doc="inner x, y extent of the box")
    wall_height: float = spec(0.06, lo=0.0, hi=0.5)
    wall_thickness: float = spec(0.01, lo=0.001, hi=0.1)
    table_height: float = spec(0.72, lo=0.0, hi=1.5, doc="z of the table top (the box floor)")


@dataclass(frozen=True)
class SafetyConfig:
    """Limits every backend enforces; margins are noted in config.yaml."""

    max_grip_force: int = spec(200, lo=0, hi=255, doc="cap on the 0-255 force command")
    max_fingertip_force: float = spec(60.0, lo=1.0, hi=500.0, doc="N; arm motion stops above this")
    min_palm_height: float = spec(0.005, lo=0.0, hi=0.5, doc="m above the table top, palm underside")
    max_palm_height: float = spec(0.45, lo=0.05, hi=2.0, doc="m above the table top")
    max_speed: float = spec(0.5, lo=0.001, hi=2.0, doc="m/s, Cartesian palm speed")
    max_yaw_rate: float = spec(3.0, lo=0.01, hi=10.0, doc="rad/s")


@dataclass(frozen=True)
class GraspConfig:
    """The grasp interaction (approach, close, lift, hold) shared by the tree, collection and evaluation."""

    approach_s: float = spec(0.3, lo=0.0, hi=5.0, doc="descent to the grasp pose")
    approach_height: float = spec(0.05, lo=0.0, hi=0.3, doc="m above the grasp pose where descent starts")
    close_s: float = spec(1.5, lo=0.1, hi=10.0, doc="time given to the fingers to close")
    lift_height: float = spec(0.15, lo=0.01, hi=0.5, doc="m")
    lift_s: float = spec(1.0, lo=0.1, hi=10.0)
    hold_s: float = spec(0.5, lo=0.0, hi=10.0)
    close_speed: int = spec(255, lo=0, hi=255)
    close_force: int = spec(150, lo=0, hi=255)
    success_height: float = spec(0.08, lo=0.01, hi=0.5, doc="m the object must rise to count as lifted")


@dataclass(frozen=True)
class SimConfig:
    gui: bool = spec(False, doc="open the pybullet GUI")
    seed: int = spec(0, lo=0, hi=2**31 - 1)
    objects: str = spec("test.yaml", doc="object set: a path, or the name of a set shipped in sim_backend/objects")


@dataclass(frozen=True)
class LocalizationConfig:
    """The touch-localization particle filter (SPEC section 1)."""

    n_particles: int = spec(5000, lo=10, hi=1_000_000)
    motion_sigma: float = spec(0.005, lo=0.0, hi=0.1, doc="m, Gaussian motion model per scan")
    touched_sigma: float = spec(0.005, lo=0.0, hi=0.2, doc="m, the motion model after a scan that touched")
    push_distance: float = spec(0.0, lo=0.0, hi=0.2,
                                doc="m: after a touch, particles move U(0, this) along that scan (0 = paper)")
    free_radius: float = spec(0.025, lo=0.0, hi=0.2, doc="m around the contact-free swept path")
    contact_radius: float = spec(0.03, lo=0.0, hi=0.2, doc="m around the contact point")
    free_weight: float = spec(0.1, lo=1e-6, hi=1.0, doc="factor for particles on the free path")
    contact_weight: float = spec(30.0, lo=1.0, hi=1000.0, doc="factor for particles near the contact")
    contact_offset: float = spec(0.03, lo=0.0, hi=0.2, doc="m past the contact for the up-weighted disc (0 = paper)")
    model: str = spec("disk", choices=("occupancy", "disk"),
                      doc="measurement model: the paper's occupancy bands, or object disks with a radius")
    radius_min: float = spec(0.01, lo=0.001, hi=0.2, doc="disk model: smallest object radius, m")
    radius_max: float = spec(0.07, lo=0.001, hi=0.3, doc="disk model: largest object radius, m")
    radius_sigma: float = spec(0.002, lo=0.0, hi=0.05, doc="disk model: radius jitter per scan, m")
    contact_sigma: float = spec(0.006, lo=1e-4, hi=0.1, doc="disk model: std of a touch vs the disk's, m")
    miss_weight: float = spec(0.1, lo=1e-6, hi=1.0, doc="disk model: factor of a predicted touch not felt")
    stray_weight: float = spec(0.0333, lo=1e-6, hi=1.0, doc="disk model: floor of a touch it does not explain")


@dataclass(frozen=True)
class ScanSection:
    """Line scans of the scan plane with one fingertip as the probe."""

    pattern: str = spec("fixed", choices=("fixed", "info_gain"), doc="the paper's sweeps, or by information")
    n_scans: int = spec(8, lo=1, hi=200)
    speed: float = spec(0.07, lo=0.005, hi=1.0, doc="m/s along the line")
    force_threshold: float = spec(1.0, lo=0.05, hi=50.0, doc="N on the probe: contact")
    probe_height: float = spec(0.02, lo=0.0, hi=0.3, doc="m above the box floor")
    margin: float = spec(0.005, lo=0.0, hi=0.2,
                         doc="m from the walls to the scan lines (plus the hand's half width at the sides)")
    fixed_axis: str = spec("x", choices=("x", "y"), doc="fixed pattern: lines run along this axis")
    object_radius: float = spec(0.03, lo=0.0, hi=0.2, doc="info_gain: prior object radius")
    hover_height: float = spec(0.15, lo=0.0, hi=0.4, doc="m, probe tip above the floor at a descent's start")
    descent_speed: float = spec(0.05, lo=0.005, hi=1.0, doc="m/s of the guarded descent to the scan plane")
    rise_speed: float = spec(0.2, lo=0.005, hi=1.0, doc="m/s of the rise after a line")
    backoff: float = spec(0.01, lo=0.0, hi=0.1, doc="m back along the line after a touch, before the rise")
    stop_force: float = spec(5.0, lo=0.1, hi=60.0, doc="N: guarded moves stop on this rise of pad force or effort")
    light_threshold: float = spec(0.35, lo=0.01, hi=50.0, doc="N: a touch, as the mean over light_window samples")
    light_window: int = spec(15, lo=1, hi=1000, doc="samples of that mean")
    rest_s: float = spec(0.2, lo=0.0, hi=5.0, doc="s at the hover after the tare: the sensors' rest reading")
    target_spread: float = spec(0.03, lo=0.0, hi=1.0, doc="m: scan on (by information) while the belief is wider")
    push_drift: float = spec(0.1, lo=0.0, hi=10.0, doc="N: push detector (CUSUM) drift, about half the push")
    push_alarm: float = spec(2.0, lo=0.0, hi=100.0, doc="N: push detector alarm (0 = off)")
    max_scans: int = spec(14, lo=1, hi=500, doc="lines of one localization at most, extra ones included")


@dataclass(frozen=True)
class PolicyConfig:
    """Which decision makers the tree uses: the paper's baselines, or learned models (later issues)."""

    initial: str = spec("random", choices=("random",), doc="initial grasp around the estimate")
    stability: str = spec("lift_test", choices=("lift_test",), doc="Stability?: baseline lift test")
    regrasp: str = spec("random", choices=("random",), doc="Adjust: baseline random re-grasp")
    encoder: str = spec("none", choices=("none",), doc="Encode: haptic features (none for the baselines)")
    p_threshold: float = spec(0.5, lo=0.0, hi=1.0, doc="Stability? succeeds above this")
    max_trials: int = spec(4, lo=1, hi=20, doc="T_max: grasps in all, the initial one included")


@dataclass(frozen=True)
class RunConfig:
    """gws-run: tick rate, stage time-outs (wall clock), records."""

    tick_hz: float = spec(100.0, lo=1.0, hi=1000.0, doc="behaviour-tree ticks per second of robot time")
    scan_timeout_s: float = spec(300.0, lo=1.0, hi=36000.0)
    grasp_timeout_s: float = spec(120.0, lo=1.0, hi=36000.0, doc="per grasp interaction stage")
    episode_timeout_s: float = spec(1200.0, lo=1.0, hi=360000.0)
    verify_s: float = spec(0.5, lo=0.0, hi=60.0, doc="extra hold before the final success label")
    record_dir: str = spec("runs", doc="run records go to RECORD_DIR/<time>/")


@dataclass(frozen=True)
class CollectSet:
    """One part of the collection protocol: which objects, how many initial grasps, how many re-grasps."""

    objects: str = spec("train.yaml", doc="object set: a path, or the name of a shipped set")
    only: list[str] = spec([], doc="names of the set's objects to use; empty: all")
    grasps: list[int] = spec([50, 55], length=2, lo=0,
                             doc="initial grasps per object: drawn uniformly in [lo, hi] (lo <= hi)")
    regrasps: list[int] = spec([1, 1], length=2, lo=0,
                               doc="random re-grasps after each initial grasp, in [lo, hi] (lo <= hi)")


@dataclass(frozen=True)
class CollectConfig:
    """gws-collect: the paper's data-collection protocol (SPEC section 6) and how it runs."""

    set1: CollectSet = spec(CollectSet())
    set2: CollectSet = spec(CollectSet(only=["metal-cylinder", "plastic-bottle", "rubber-block", "plush-roll",
                                             "jenga-block", "glass-vial", "ceramic-bowl"],
                                       grasps=[80, 100], regrasps=[2, 3]))
    vision_xy_sigma: float = spec(0.01, lo=0.0, hi=0.2, doc="m, noise of the vision grasp's x and y")
    vision_theta_sigma: float = spec(0.3, lo=0.0, hi=3.2, doc="rad, noise of its yaw")
    vision_z_sigma: float = spec(0.015, lo=0.0, hi=0.2, doc="m, noise of its height")
    vision_explore: float = spec(0.25, lo=0.0, hi=1.0, doc="probability of a random mode instead of the footprint's")
    frame_scale: int = spec(2, lo=1, hi=64, doc="frames are stored at the camera's resolution divided by this")
    depth: bool = spec(True, doc="store depth frames next to RGB")
    shard_episodes: int = spec(10, lo=1, hi=10_000, doc="episodes (initial grasp + re-grasps) per shard file")
    workers: int = spec(0, lo=0, hi=1024, doc="worker processes; 0: one per core")


# --- device sections: one dataclass per type -------------------------------------------------------------
@dataclass(frozen=True)
class SimWristArmConfig:
    """A kinematic wrist (the gripper's palm driven by a constraint); it never enters the table or walls."""

    BACKEND: ClassVar[str] = "gws.sim_backend.robot:build_wrist"
    type: str = "sim_wrist"
    speed: float = spec(0.25, lo=0.001, hi=2.0, doc="default Cartesian speed, m/s")
    transit_height: float = spec(0.12, lo=0.02, hi=0.5, doc="m above the table for moves over the walls")
    max_force: float = spec(400.0, lo=1.0, hi=5000.0, doc="N the wrist constraint may exert")


@dataclass(frozen=True)
class SimGripperConfig:
    BACKEND: ClassVar[str] = "gws.sim_backend.robot:build_gripper"
    type: str = "sim"
    activation_s: float = spec(0.2, lo=0.0, hi=10.0, doc="time the activation takes")
    mode_change_s: float = spec(0.3, lo=0.0, hi=10.0, doc="time a mode change takes")


@dataclass(frozen=True)
class SimSensorsConfig:
    """Fingertip sensors from the pad contact forces plus a sensor model."""

    BACKEND: ClassVar[str] = "gws.sim_backend.robot:build_sensors"
    type: str = "sim"
    rate_hz: float = spec(100.0, lo=1.0, hi=1000.0)
    noise_std: float = spec(0.2, lo=0.0, hi=10.0, doc="N, Gaussian white noise per axis")
    bias_std: float = spec(0.05, lo=0.0, hi=10.0, doc="N, per-axis offset drawn once per connect")
    quantization: float = spec(0.01, lo=0.0, hi=1.0, doc="N per count; 0 disables")
    lowpass_hz: float = spec(30.0, lo=0.0, hi=500.0, doc="first-order low-pass cut-off; 0 disables")


@dataclass(frozen=True)
class SimCameraConfig:
    """A head-mounted RGB-D camera looking down at the box."""

    BACKEND: ClassVar[str] = "gws.sim_backend.robot:build_camera"
    type: str = "sim"
    width: int = spec(160, lo=8, hi=4096)
    height: int = spec(120, lo=8, hi=4096)
    fov_deg: float = spec(55.0, lo=5.0, hi=150.0, doc="vertical field of view")
    eye: list[float] = spec([0.15, 0.0, 1.45], length=3, doc="camera position (Fetch head, roughly)")
    target: list[float] = spec([0.70, 0.0, 0.72], length=3, doc="point the camera looks at")
    near: float = spec(0.05, lo=0.001, hi=10.0)
    far: float = spec(3.0, lo=0.01, hi=100.0)


# --- real gripper and sensors (gws.hal.robotiq, gws.hal.optoforce) and their emulated sim_ twins -------------
@dataclass(frozen=True)
class RobotiqDriverOptions:
    """The driver keys every Robotiq 3F type shares (the real TCP and RTU links and the emulated sim one)."""

    timeout_s: float = spec(0.2, lo=0.01, hi=10.0, doc="per request; a dead link shows after (retries + 1) x this")
    retries: int = spec(1, lo=0, hi=10, doc="re-sends of a request that got no reply")
    activation_timeout_s: float = spec(20.0, lo=0.1, hi=300.0, doc="the activation sequence must end within this")
    mode_change_timeout_s: float = spec(10.0, lo=0.1, hi=300.0)
    motion_timeout_s: float = spec(10.0, lo=0.1, hi=300.0, doc="blocking waits for the fingers to stop")
    ack_timeout_s: float = spec(1.0, lo=0.01, hi=10.0, doc="a command must show in the status (its echo) by then")
    poll_s: float = spec(0.01, lo=0.001, hi=1.0,
                         doc="status polls of blocking waits (the 3F updates at 100 Hz over TCP, 200 Hz over RTU)")
    fault_retries: int = spec(3, lo=0, hi=20, doc="re-sends of the last command on a minor fault")
    fault_timeout_s: float = spec(3.0, lo=0.0, hi=60.0, doc="priority and minor faults are waited out this long")


@dataclass(frozen=True)
class RobotiqTcpConfig(RobotiqDriverOptions):
    """The Robotiq 3F over Modbus TCP (HARDWARE.md A.1): FC16 at register 0, FC04 at register 0."""

    BACKEND: ClassVar[str] = "gws.hal.robotiq.device:build_tcp"
    type: str = "robotiq_tcp"
    host: str = spec("192.168.1.11", doc="the gripper's IP address (factory default 192.168.1.11)")
    port: int = spec(502, lo=1, hi=65535)
    unit: int = spec(2, lo=0, hi=255, doc="Modbus unit id (the 3F answers on 2)")


@dataclass(frozen=True)
class RobotiqRtuConfig(RobotiqDriverOptions):
    """The Robotiq 3F over Modbus RTU (HARDWARE.md A.1): 8N1, FC16 at 0x03E8, FC03 at 0x07D0."""

    BACKEND: ClassVar[str] = "gws.hal.robotiq.device:build_rtu"
    type: str = "robotiq_rtu"
    port: str = spec("/dev/robotiq", doc="the RS-485 adapter's serial port")
    baudrate: int = spec(115200, lo=1200, hi=1_000_000, doc="the 3F talks at 115200")
    slave: int = spec(9, lo=1, hi=247, doc="Modbus slave id (the 3F answers on 9)")


@dataclass(frozen=True)
class SimRobotiqConfig(RobotiqDriverOptions):
    """The simulated 3F served by the Modbus emulator and driven by the real driver (times are simulated)."""

    BACKEND: ClassVar[str] = "gws.sim_backend.emulated_devices:build_sim_robotiq"
    type: str = "sim_robotiq"
    link: str = spec("tcp", choices=("tcp", "rtu"), doc="Modbus TCP on 127.0.0.1, or Modbus RTU on a pty")
    activation_s: float = spec(0.2, lo=0.0, hi=10.0, doc="time the simulated activation takes")
    mode_change_s: float = spec(0.3, lo=0.0, hi=10.0, doc="time a simulated mode change takes")
    # the emulated links answer from this process: shorter waits than a real 3F needs
    timeout_s: float = spec(0.5, lo=0.01, hi=10.0, doc="per request (wall clock)")
    activation_timeout_s: float = spec(5.0, lo=0.1, hi=300.0)
    mode_change_timeout_s: float = spec(5.0, lo=0.1, hi=300.0)
    ack_timeout_s: float = spec(0.5, lo=0.01, hi=10.0)


@dataclass(frozen=True)
class OptoForceConfig:
    """OptoForce 3-axis sensors through OptoForce DAQs (USB CDC serial, HARDWARE.md B)."""

    BACKEND: ClassVar[str] = "gws.hal.optoforce.device:build"
    type: str = "optoforce"
    ports: list[str] = spec(["/dev/optoforce_a", "/dev/optoforce_b", "/dev/optoforce_c"],
                            doc="3 single-channel DAQs (fingers A, B, C) or 1 four-channel DAQ")
    channels: list[int] = spec([1, 2, 3], length=3, lo=1, hi=4, doc="4-channel DAQ: the channels of fingers A, B, C")
    baudrate: int = spec(1_000_000, lo=9600, hi=12_000_000, doc="the datasheet's value (a USB CDC port ignores it)")
    sensitivity: list[list[float]] = spec([[0.0, 0.0, 0.0]] * 3, length=3, lo=-1e6, hi=1e6,
                                          doc="counts/N per finger A, B, C and axis Fx, Fy, Fz, from each sensor's "
                                              "sensitivity report (required; a negative value flips that axis)")
    speed: int = spec(10, lo=1, hi=100, doc="1, 3, 10, 33 or 100 = 1000, 333, 100, 30, 10 samples/s")
    filter: int = spec(4, lo=0, hi=6, doc="DAQ low-pass: 0 none, 1 500 Hz, 2 150, 3 50, 4 15, 5 5, 6 1.5 Hz")
    zero_on_connect: bool = spec(True, doc="zero the DAQs when connecting (tare() itself works on the host)")
    read_timeout_s: float = spec(0.05, lo=0.001, hi=5.0, doc="longest wait of the reader thread for bytes")
    dead_timeout_s: float = spec(0.5, lo=0.01, hi=60.0, doc="no frame from a DAQ for this long: a dead sensor")
    config_timeout_s: float = spec(1.0, lo=0.01, hi=60.0, doc="for the configuration reply and the first frame")


@dataclass(frozen=True)
class SimOptoForceConfig:
    """Simulated fingertip forces sampled at 1 kHz, sent as DAQ frames on ptys, read by the real driver."""

    BACKEND: ClassVar[str] = "gws.sim_backend.emulated_devices:build_sim_optoforce"
    type: str = "sim_optoforce"
    layout: str = spec("single", choices=("single", "quad"), doc="3 single-channel DAQs, or one 4-channel DAQ")
    channels: list[int] = spec([1, 2, 3], length=3, lo=1, hi=4, doc="quad: the channels of fingers A, B, C")
    sensitivity: list[list[float]] = spec([[400.0, 400.0, 400.0]] * 3, length=3, lo=-1e6, hi=1e6,
                                          doc="counts/N per finger and axis (emulator and driver alike)")
    speed: int = spec(10, lo=1, hi=100, doc="1, 3, 10, 33 or 100 = 1000, 333, 100, 30, 10 samples/s")
    filter: int = spec(4, lo=0, hi=6, doc="the emulated DAQ's low-pass (first order) at 1 kHz")
    zero_on_connect: bool = spec(True)
    read_timeout_s: float = spec(0.05, lo=0.001, hi=5.0)
    dead_timeout_s: float = spec(0.5, lo=0.01, hi=60.0, doc="simulated seconds")
    config_timeout_s: float = spec(1.0, lo=0.01, hi=60.0, doc="simulated seconds")
    noise_std: float = spec(0.9, lo=0.0, hi=10.0, doc="N per axis at 1 kHz: about 0.2 N after the 15 Hz filter")
    bias_std: float = spec(0.05, lo=0.0, hi=10.0, doc="N, per-axis offset drawn once")


@dataclass(frozen=True)
class SimFetchArmConfig:
    """The simulated Fetch arm: our Fetch model beside the table carrying the 3F, moving by IK and OMPL-planned
    joint trajectories within its joint velocity limits (slower than sim_wrist, which teleports transits)."""

    BACKEND: ClassVar[str] = "gws.sim_backend.fetch_arm:build_fetch_arm"
    type: str = "sim_fetch"
    planner: str = spec("rrtconnect", choices=("rrtconnect", "est"), doc="OMPL RRTConnect, or our EST (the paper's)")
    planning_time: float = spec(1.0, lo=0.01, hi=60.0, doc="s per planning attempt")
    planning_attempts: int = spec(3, lo=1, hi=20, doc="attempts before the motion counts as impossible")
    velocity_scaling: float = spec(1.0, lo=0.01, hi=1.0, doc="fraction of the joint velocity limits")
    acceleration_scaling: float = spec(1.0, lo=0.01, hi=1.0, doc="fraction of the joint acceleration limits")
    collision_padding: float = spec(0.01, lo=0.0, hi=0.1, doc="m the planner adds to the table and walls")
    torso_height: float = spec(0.38, lo=0.0, hi=0.38615, doc="m of torso lift, fixed while the arm moves")
    base_position: list[float] = spec([0.08, 0.0], length=2, doc="x, y of base_link in the world")
    base_yaw: float = spec(0.0, lo=-3.1416, hi=3.1416, doc="rad")
    table_edge: float = spec(0.35, lo=-2.0, hi=2.0, doc="x of the table's near edge: nearer, no table")
    start: str = spec("tuck", choices=("tuck", "home"), doc="arm posture at start: tucked, or over the box")
    speed: float = spec(0.25, lo=0.001, hi=2.0, doc="default Cartesian speed, m/s")
    transit_height: float = spec(0.12, lo=0.02, hi=0.5, doc="m above the table for moves over the walls")
    max_force: float = spec(400.0, lo=1.0, hi=5000.0, doc="N the mount constraint may exert on the 3F body")


@dataclass(frozen=True)
class FetchRosbridgeConfig:
    """The real Fetch arm through rosbridge: trajectories planned here, executed by the robot's
    FollowJointTrajectory controller; joint states from /joint_states."""

    BACKEND: ClassVar[str] = "gws.hal.fetch.rosbridge:build"
    type: str = "fetch_rosbridge"
    host: str = spec("localhost", doc="the robot (rosbridge_websocket) host name or address")
    port: int = spec(9090, lo=1, hi=65535)
    controller: str = spec("arm_controller", choices=("arm_controller", "arm_with_torso_controller"),
                           doc="its follow_joint_trajectory action gets the goals")
    connect_timeout: float = spec(5.0, lo=0.1, hi=120.0, doc="s to open the websocket and see joint states")
    server_timeout: float = spec(3.0, lo=0.1, hi=120.0, doc="s to hear the action server's status")
    state_timeout: float = spec(0.5, lo=0.01, hi=10.0, doc="s: older joint states count as lost")
    goal_slack: float = spec(2.0, lo=0.0, hi=60.0, doc="s past a trajectory's end before its goal counts as lost")
    min_force_limit: float = spec(15.0, lo=0.0, hi=500.0, doc="N, floor of guarded-move limits (effort noise)")
    dry_run: bool = spec(False, doc="plan and log trajectories, send nothing (the arm stays still)")
    planner: str = spec("rrtconnect", choices=("rrtconnect", "est"), doc="OMPL RRTConnect, or our EST (the paper's)")
    planning_time: float = spec(1.0, lo=0.01, hi=60.0, doc="s per planning attempt")
    planning_attempts: int = spec(3, lo=1, hi=20, doc="attempts before the motion counts as impossible")
    velocity_scaling: float = spec(0.3, lo=0.01, hi=1.0, doc="fraction of the joint velocity limits")
    acceleration_scaling: float = spec(0.3, lo=0.01, hi=1.0, doc="fraction of the joint acceleration limits")
    collision_padding: float = spec(0.02, lo=0.0, hi=0.1, doc="m the planner adds to the table and walls")
    torso_height: float = spec(0.38, lo=0.0, hi=0.38615, doc="m; raised there at activation")
    base_position: list[float] = spec([0.08, 0.0], length=2, doc="x, y of base_link in the world frame")
    base_yaw: float = spec(0.0, lo=-3.1416, hi=3.1416, doc="rad")
    table_edge: float = spec(0.35, lo=-2.0, hi=2.0, doc="x of the table's near edge (world frame)")
    speed: float = spec(0.25, lo=0.001, hi=1.0, doc="default Cartesian speed, m/s (move_to's straight parts)")
    transit_height: float = spec(0.25, lo=0.02, hi=0.6, doc="m above the table for moves over the walls")


@dataclass(frozen=True)
class NoCameraConfig:
    """No camera: the real robot runs without one (the method is tactile only)."""

    BACKEND: ClassVar[str] = "gws.hal.builders:build_nothing"
    type: str = "none"


DEVICE_TYPES: dict[str, dict[str, type]] = {
    "arm": {"sim_wrist": SimWristArmConfig, "sim_fetch": SimFetchArmConfig, "fetch_rosbridge": FetchRosbridgeConfig},
    "gripper": {"sim": SimGripperConfig, "robotiq_tcp": RobotiqTcpConfig, "robotiq_rtu": RobotiqRtuConfig,
                "sim_robotiq": SimRobotiqConfig},
    "sensors": {"sim": SimSensorsConfig, "optoforce": OptoForceConfig, "sim_optoforce": SimOptoForceConfig},
    "camera": {"sim": SimCameraConfig, "none": NoCameraConfig},
}


def register_device_type(section: str, type_name: str, cls: type) -> None:
    """Adds a backend type (e.g. ``gripper: robotiq_tcp``) with its options dataclass to the schema."""
    DEVICE_TYPES.setdefault(section, {})[type_name] = cls


@dataclass(frozen=True)
class Config:
    physics: PhysicsConfig
    workspace: WorkspaceConfig
    safety: SafetyConfig
    grasp: GraspConfig
    sim: SimConfig
    localization: LocalizationConfig
    scan: ScanSection
    policy: PolicyConfig
    run: RunConfig
    collect: CollectConfig
    arm: Any
    gripper: Any
    sensors: Any
    camera: Any
    source: str = ""

    def with_overrides(self, **sections: Any) -> Config:
        """A copy with whole sections or ``section={key: value}`` changes replaced (validated types kept)."""
        changes = {}
        for name, value in sections.items():
            current = getattr(self, name)
            changes[name] = dataclasses.replace(current, **value) if isinstance(value, dict) else value
        return dataclasses.replace(self, **changes)


_SECTIONS = {f.name: f for f in dataclasses.fields(Config) if f.name != "source"}


# --- loading -------------------------------------------------------------------------------------------------
def read_yaml(path: str | Path) -> dict[str, Any]:
    """Reads a YAML mapping, turning every failure into a :class:`ConfigError` naming the file."""
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise ConfigError(path, "", str(path), "an existing YAML file", "does not exist") from None
    except OSError as e:
        raise ConfigError(path, "", str(path), "a readable YAML file", f"cannot be read ({e.strerror})") from e
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise ConfigError(path, "", "<file>", "valid YAML", f"is not valid YAML{at}") from e
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(path, "", type(data).__name__, "a mapping of section names to sections",
                          "is not a mapping")
    return data


def load_config(path: str | Path | None = None) -> Config:
    """The default configuration, with the file ``path`` (if given) laid over it, validated."""
    raw = read_yaml(DEFAULT_CONFIG)
    sources: dict[str, str] = {}
    _mark(raw, "", str(DEFAULT_CONFIG), sources)
    if path is not None:
        user = read_yaml(path)
        _overlay(raw, user, "", str(path), sources)
    cfg = _build_config(raw, sources)
    return dataclasses.replace(cfg, source=str(path) if path is not None else str(DEFAULT_CONFIG))


def _mark(tree: Any, prefix: str, src: str, sources: dict[str, str]) -> None:
    if isinstance(tree, dict):
        for k, v in tree.items():
            key = f"{prefix}{k}"
            sources[key] = src
            _mark(v, key + ".", src, sources)


def _overlay(base: dict, top: dict, prefix: str, src: str, sources: dict[str, str]) -> None:
    for k, v in top.items():
        key = f"{prefix}{k}"
        replace_section = (prefix == "" and isinstance(v, dict) and isinstance(base.get(k), dict)
                           and "type" in v and v["type"] != base[k].get("type"))
        if isinstance(v, dict) and isinstance(base.get(k), dict) and not replace_section:
            sources[key] = src
            _overlay(base[k], v, key + ".", src, sources)
        else:
            base[k] = v
            sources[key] = src
            _mark(v, key + ".", src, sources)


def _build_config(raw: dict[str, Any], sources: dict[str, str]) -> Config:
    default_src = str(DEFAULT_CONFIG)

    def src(key: str) -> str:
        return sources.get(key, default_src)

    for name in raw:
        if name not in _SECTIONS:
            raise ConfigError(src(name), name, raw[name], f"one of the sections {', '.join(_SECTIONS)}",
                              "is an unknown section")
    built: dict[str, Any] = {}
    for name in _SECTIONS:
        section = raw.get(name, {})
        if not isinstance(section, dict):
            raise ConfigError(src(name), name, section, "a mapping of keys to values", "is not a mapping")
        if name in DEVICE_TYPES:
            kinds = DEVICE_TYPES[name]
            type_name = section.get("type")
            if type_name not in kinds:
                raise ConfigError(src(f"{name}.type"), f"{name}.type", type_name,
                                  f"one of {', '.join(sorted(kinds))}", "is not a known device type")
            built[name] = build_dataclass(kinds[type_name], section, name, src)
        else:
            built[name] = build_dataclass(_SECTION_TYPES[name], section, name, src)
    return Config(**built)


_SECTION_TYPES = {"physics": PhysicsConfig, "workspace": WorkspaceConfig, "safety": SafetyConfig,
                  "grasp": GraspConfig, "sim": SimConfig,
                  "localization": LocalizationConfig, "scan": ScanSection, "policy": PolicyConfig,
                  "run": RunConfig, "collect": CollectConfig}


def build_dataclass(cls: type, raw: dict[str, Any], prefix: str, src: Any) -> Any:
    """Validates ``raw`` against the dataclass ``cls`` and returns an instance.

    ``src`` is a file name or a function from a dotted key to the file it came from."""
    where = src if callable(src) else (lambda _key, s=src: str(s))
    hints = typing.get_type_hints(cls)
    known = {f.name: f for f in dataclasses.fields(cls)}
    for key in raw:
        if key not in known:
            dotted = f"{prefix}.{key}" if prefix else str(key)
            raise ConfigError(where(dotted), dotted, raw[key], f"one of the keys {', '.join(known)}",
                              "is an unknown key")
    values = {}
    for name, f in known.items():
        dotted = f"{prefix}.{name}" if prefix else name
        if name not in raw:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise ConfigError(where(prefix or name), dotted, None, "a value", "is missing")
            continue
        values[name] = _check(raw[name], hints[name], f.metadata, dotted, where(dotted))
    return cls(**values)


def _check(value: Any, hint: Any, meta: Any, key: str, file: str) -> Any:
    meta = dict(meta)
    origin = typing.get_origin(hint)
    if origin in (types.UnionType, typing.Union):
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        if value is None:
            return None
        hint, origin = args[0], typing.get_origin(args[0])
    if dataclasses.is_dataclass(hint):
        if not isinstance(value, dict):
            raise ConfigError(file, key, value, "a mapping", "is not a mapping")
        return build_dataclass(typing.cast(type, hint), value, key, file)
    if origin is list:
        (item,) = typing.get_args(hint)
        n = meta.get("length")
        if not isinstance(value, list) or (n is not None and len(value) != n):
            size = f"{n} " if n is not None else ""
            raise ConfigError(file, key, value, f"a list of {size}{_type_name(item)}s", "has the wrong shape")
        return [_check(v, item, meta, f"{key}[{i}]", file) for i, v in enumerate(value)]
    if hint is bool:
        if not isinstance(value, bool):
            raise ConfigError(file, key, value, "true or false", "has the wrong type")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(file, key, value, f"an integer{_range_text(meta)}", "has the wrong type")
        _check_range(value, meta, key, file, "an integer")
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
            raise ConfigError(file, key, value, f"a number{_range_text(meta)}", "has the wrong type")
        _check_range(value, meta, key, file, "a number")
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            raise ConfigError(file, key, value, "a string", "has the wrong type")
        choices = meta.get("choices")
        if choices and value not in choices:
            raise ConfigError(file, key, value, f"one of {', '.join(choices)}", "is not allowed")
        return value
    raise TypeError(f"schema field {key} has an unsupported type {hint!r}")


def _type_name(hint: Any) -> str:
    return {float: "number", int: "integer", str: "string", bool: "boolean"}.get(hint, str(hint))


def _range_text(meta: dict) -> str:
    lo, hi = meta.get("lo"), meta.get("hi")
    if lo is not None and hi is not None:
        return f" in [{lo}, {hi}]"
    if lo is not None:
        return f" >= {lo}"
    if hi is not None:
        return f" <= {hi}"
    return ""


def _check_range(value: float, meta: dict, key: str, file: str, kind: str) -> None:
    lo, hi = meta.get("lo"), meta.get("hi")
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        raise ConfigError(file, key, value, f"{kind}{_range_text(meta)}", "is out of range")
