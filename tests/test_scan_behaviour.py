"""ScanWorkspace: touch localization in the simulator, its state machine on the in-memory fakes, and
clip_line's geometry."""

from __future__ import annotations

import math

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from gws.app.config import load_config
from gws.app.wiring import probe_geometry, tree_parts
from gws.behaviors.scan import ScanWorkspace, clip_line
from gws.hal.fake import fake_robot
from gws.hal.types import GraspPose
from gws.planners.measurement.occupancy import MeasurementModel
from gws.planners.particle_filter import ParticleFilter
from gws.planners.scan import ScanLine, ScanSettings
from gws.skills.probe import ProbeGeometry

BOX_CENTER, BOX_SIZE, FLOOR = (0.70, 0.0), (0.40, 0.30), 0.72


@pytest.fixture(autouse=True)
def clean_blackboard():
    py_trees.blackboard.Blackboard.clear()
    yield
    py_trees.blackboard.Blackboard.clear()


def run_scan(scan: ScanWorkspace, robot, max_ticks: int = 20000, on_tick=None) -> None:  # noqa: ANN001
    for _ in range(max_ticks):
        scan.tick_once()
        if on_tick is not None:
            on_tick(scan)
        if scan.status is not Status.RUNNING:
            break
        robot.clock.sleep(0.01)
    assert scan.status is Status.SUCCESS, scan.feedback_message


# --- (1) in the simulator ----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def sim():
    from gws.sim_backend.sim_robot import make_sim_robot

    cfg = load_config()
    robot = make_sim_robot(cfg, seed=3)
    robot.connect()
    robot.activate()
    yield cfg, robot
    robot.safe_stop()
    robot.extras["world"].close()


@pytest.mark.parametrize("pose", [(0.62, -0.05, 0.3), (0.80, 0.06, 1.2)])
def test_scan_localizes_a_box_in_the_simulator_without_pushing_it(sim, pose) -> None:
    from gws.sim_backend.object_set import ObjectSpec

    cfg, robot = sim
    world = robot.extras["world"]
    box = ObjectSpec(name="box-5x6x8", urdf=None, primitive={"shape": "box", "size": [0.05, 0.06, 0.08]},
                     scale=1.0, material="wood", mass=0.2)
    robot.arm.teleport(GraspPose(0.70, 0.0, FLOOR + 0.30, 0.0))  # clear of the object to be placed
    world.place_object(box, *pose)
    robot.clock.sleep(0.3)
    before = world.object_pose()[0][:2].copy()
    parts = tree_parts(cfg)
    scan = ScanWorkspace(parts.scan, parts.make_filter, parts.box_center, parts.box_size, parts.floor_z,
                         parts.probe)
    scan.setup(robot=robot, rng=np.random.default_rng(7))
    run_scan(scan, robot)
    after = world.object_pose()[0][:2]
    pushed = float(np.hypot(*(after - before)))
    error = float(np.hypot(*(np.asarray(scan.bb.estimate) - after)))
    assert sum(p["contact"] is not None for p in scan.bb.probes) >= 2
    assert error < 0.02, f"error {100 * error:.1f} cm"
    assert pushed < 0.015, f"pushed {100 * pushed:.1f} cm"


# --- (2) the state machine on the fakes ------------------------------------------------------------------
DISK = (0.62, 0.04, 0.03)
"""An object's footprint for the fake sensors: (x, y, radius); the second of two lines (y = +0.045,
run towards -x) meets it."""
POST = (0.655, 0.0, 0.02)
"""A tall post under the start of the only line (y = 0, from x = 0.655 towards +x): it blocks the descent
there, and the line run from its other end meets it."""


def fake_setup(n_scans: int = 2, post: bool = False, motion: dict | None = None, light: bool = False):
    probe = probe_geometry()
    robot = fake_robot(speed=0.1)
    robot.connect()
    robot.activate()
    arm = robot.arm

    def force(t: float) -> np.ndarray:
        out = np.zeros(12, np.float32)
        pose = arm.pose()
        tip_z = pose.z - probe.offset[2]
        tx, ty = probe.tip_of(pose)
        x, y, r = DISK
        depth = r - math.hypot(tx - x, ty - y)
        if light and tip_z < FLOOR + 0.05 and depth > 0:  # a light object slides ahead on 0.2 N
            out[0:4] = (0.2, 0.0, 0.0, -0.2)  # along A's push axis, -z of its sensor
        elif tip_z < FLOOR + 0.05 and depth > 0:  # a touch on A's shell, rising with the depth
            out[0:4] = (2000 * depth, 0.0, 0.0, 2000 * depth)
        if post:
            x, y, r = POST
            if tip_z < FLOOR + 0.10 and math.hypot(tx - x, ty - y) < r:
                out[0:4] = (5.0, 0.0, 0.0, 5.0)
        return out

    robot.sensors.force = force
    targets: list[tuple[str, tuple[float, float, float]]] = []
    move_linear, move_to = arm.move_linear, arm.move_to

    inner = [False]  # the fake's move_linear goes through move_to

    def log_linear(x: float, y: float, z: float, speed: float | None = None, *,
                   force_limit: float | None = None) -> None:
        targets.append(("linear", (x, y, z)))
        inner[0] = True
        try:
            move_linear(x, y, z, speed, force_limit=force_limit)
        finally:
            inner[0] = False

    def log_to(pose: GraspPose, speed: float | None = None) -> None:
        if not inner[0]:
            targets.append(("to", (pose.x, pose.y, pose.z)))
        move_to(pose, speed)

    arm.move_linear, arm.move_to = log_linear, log_to
    # the settings these cases were written for: 0.1 m/s, no push detector, no extra lines (then ``motion``)
    settings = {"push_alarm": 0.0, "target_spread": 0.0, **(motion or {})}
    cfg = ScanSettings(n_scans=n_scans, margin=0.005, probe_height=0.02, speed=0.1, **settings)

    def make(rng: np.random.Generator) -> ParticleFilter:
        return ParticleFilter(BOX_CENTER, BOX_SIZE, 2000, model=MeasurementModel(), rng=rng)

    scan = ScanWorkspace(cfg, make, BOX_CENTER, BOX_SIZE, FLOOR, probe)
    scan.setup(robot=robot, rng=np.random.default_rng(0))
    return scan, robot, probe, targets


def phases_of(scan: ScanWorkspace, robot) -> list[str]:  # noqa: ANN001
    seen: list[str] = []

    def note(s: ScanWorkspace) -> None:
        if not seen or seen[-1] != s.phase:
            seen.append(s.phase)

    run_scan(scan, robot, on_tick=note)
    return seen


def test_fake_scan_runs_posture_hover_descend_probe_rise_and_books_the_contact() -> None:
    scan, robot, probe, targets = fake_setup(n_scans=2)
    seen = phases_of(scan, robot)
    assert seen[:2] == ["posture-mode", "posture-wait"]  # (phases as left by each tick)
    line = ["next", "hover", "rest", "descend", "sweep"]
    # the first line (y = -0.045) misses the disk: free, rise; the second runs back through the disk:
    # contact, back-off, rise
    assert seen[2:] == [*line, "rise", *line, "backoff", "rise", "next"]
    probes = scan.bb.probes
    assert len(probes) == 2 and probes[0]["contact"] is None
    assert robot.gripper.position == probe.position
    assert probes[1]["contact"] is not None
    # the contact is on the disk's rim, on the side the line came from (it runs -x)
    cx, cy = probes[1]["contact"]
    x, y, r = DISK
    assert cx == pytest.approx(x + math.sqrt(r * r - (cy - y) ** 2), abs=0.004)
    # each line: over its start, down to the scan plane, along it
    kinds = [k for k, _ in targets]
    assert kinds[:4] == ["to", "linear", "linear", "linear"]
    z_plane = FLOOR + 0.02 + probe.offset[2]
    assert targets[1][1][2] == pytest.approx(z_plane)
    assert targets[0][1][2] == pytest.approx(FLOOR + ScanSettings().hover_height + probe.offset[2])


def test_fake_scan_blocked_descent_retries_the_line_reversed() -> None:
    scan, robot, probe, targets = fake_setup(n_scans=1, post=True)
    seen = phases_of(scan, robot)
    # the descent onto the post rises at once and sweeps the line from its other end, into the post
    assert seen[2:] == ["next", "hover", "rest", "descend", "rise", "next", "hover", "rest", "descend",
                        "sweep", "backoff", "rise", "next"]
    (p,) = scan.bb.probes
    assert p["start"][0] > p["end"][0]  # the reversed line: +x to -x
    assert p["start"][0] == pytest.approx(BOX_CENTER[0] + BOX_SIZE[0] / 2 - 0.005 - probe.rear)
    x, y, r = POST
    assert p["contact"] is not None and p["contact"][0] == pytest.approx(x + r, abs=0.003)
    assert scan.skipped == 0
    hovers = [xyz for k, xyz in targets if k == "to"]
    assert len(hovers) == 2 and hovers[1][0] > hovers[0][0]


@pytest.mark.parametrize("alarm", [0.0, 2.0])
def test_a_light_push_below_both_thresholds_is_felt_by_the_push_detector_only(alarm: float) -> None:
    """0.2 N along A's push axis: under the 1 N and the 0.35 N (mean) thresholds; the CUSUM with a 0.1 N
    drift passes 2.0 after 20 samples (0.2 s, 2 cm at 0.1 m/s)."""
    scan, robot, probe, _ = fake_setup(n_scans=2, motion={"push_alarm": alarm}, light=True)
    phases_of(scan, robot)
    hit = scan.bb.probes[1]["contact"]
    if alarm == 0.0:
        assert hit is None
        return
    assert hit is not None and scan.bb.probes[1]["finger"] == "A"
    x, y, r = DISK
    rim = x + math.sqrt(r * r - (hit[1] - y) ** 2)  # where the probe met the disk (the line runs -x)
    assert 0.015 < rim - hit[0] < 0.03


# --- (3) clip_line --------------------------------------------------------------------------------------
def test_clip_line_shortens_a_start_too_close_to_a_wall_by_the_hands_rear() -> None:
    probe = probe_geometry()
    lo, hi = (0.5, -0.15), (0.9, 0.15)
    out = clip_line(ScanLine((0.51, 0.0), (0.89, 0.0), 0.74), lo, hi, probe, clearance=0.005)
    assert out is not None
    assert out.start[0] == pytest.approx(0.5 + 0.005 + probe.rear)
    assert out.end[0] == pytest.approx(0.89)
    back = clip_line(ScanLine((0.89, 0.0), (0.51, 0.0), 0.74), lo, hi, probe, clearance=0.005)
    assert back is not None and back.start[0] == pytest.approx(0.9 - 0.005 - probe.rear)


def test_clip_line_too_close_to_a_side_wall_is_none() -> None:
    probe = ProbeGeometry(offset=(0.0, 0.07, 0.12), lead=math.pi / 2, rear=0.15, half_width=0.055)
    lo, hi = (0.5, -0.15), (0.9, 0.15)
    assert clip_line(ScanLine((0.55, 0.13), (0.85, 0.13), 0.74), lo, hi, probe) is None
    inside = clip_line(ScanLine((0.55, 0.15 - 0.005 - 0.055), (0.85, 0.15 - 0.005 - 0.055), 0.74), lo, hi, probe)
    assert inside is not None


@pytest.mark.parametrize(("target", "lines"), [(0.0, 2), (0.03, 5), (0.5, 2)])
def test_scanning_goes_on_while_the_belief_is_wide(target: float, lines: int) -> None:
    """After the 2 planned lines, more (the most informative ones) while the spread is above the target:
    off (0), up to max_scans (3 cm: two lines leave a wide belief), or none needed (50 cm)."""
    scan, robot, _, _ = fake_setup(n_scans=2, motion={"target_spread": target, "max_scans": 5})
    run_scan(scan, robot)
    assert len(scan.bb.probes) + scan.skipped == lines
    assert scan.extra_scans == lines - 2
    if target > 0:  # each extra line began with the belief wider than the target; it stopped at the target
        spreads = [b.spread for b in scan.bb.beliefs]
        assert all(s > target for s in spreads[1:lines - 1])
        assert lines == 5 or spreads[-1] <= target
