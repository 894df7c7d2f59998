"""The simulated arms' guard: the effort-based force estimate (noise, rate, latency, floor), a guard that is on for
the whole guarded move (its settle included), a drive that cannot press a static body far past the threshold, the
back-off after a stop, the truth counters, and transit heights from the workspace, not the object."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from gws.app.config import SimFetchArmConfig, load_config
from gws.description.hand import FINGER_REACH
from gws.hal.limits import workspace_transit_z
from gws.hal.types import GraspPose, GripperMode
from gws.hal.wait import wait_until
from gws.sim_backend.effort import EffortMonitor, external_force, static_normal_force
from gws.sim_backend.object_set import load_object_set
from gws.sim_backend.sim_robot import make_sim_robot
from gws.sim_backend.wrist import GUARD_DRIVE_MARGIN


# --- the estimate on its own, on a stand-in world -----------------------------------------------------------
class _World:
    """Just what EffortMonitor reads: the time and one contact row of a force along z on body 1."""

    def __init__(self) -> None:
        self.time = 0.0
        self.fz = 0.0

    def contacts(self, body: int) -> tuple:
        row = (0, body, 2, -1, -1, (0, 0, 0), (0, 0, 0), (0.0, 0.0, 1.0), 0.0, self.fz, 0.0, (1.0, 0.0, 0.0),
               0.0, (0.0, 1.0, 0.0))
        return (row,)


def _monitor(world: _World, seed: int = 0, **kw: float) -> EffortMonitor:
    opts = dict(noise_std=2.0, rate_hz=100.0, latency_s=0.04, min_force_limit=15.0) | kw
    return EffortMonitor(world, 1, rng=np.random.default_rng(seed), **opts)  # type: ignore[arg-type]


def _trip_time(world: _World, mon: EffortMonitor, force_at: float, force: float, hz: float = 240.0) -> float | None:
    for k in range(int(2.0 * hz)):
        world.time = k / hz
        world.fz = force if world.time >= force_at else 0.0
        if mon.tick():
            return world.time
    return None


def test_the_estimate_stops_one_latency_after_the_force_and_never_below_the_floor() -> None:
    w = _World()
    mon = _monitor(w, noise_std=0.0)
    mon.start(5.0)  # the scan's 5 N: floored at 15 N
    assert mon.limit == 15.0
    assert _trip_time(w, mon, 0.5, 14.0) is None  # under the floor: never
    w.time = 0.0
    mon.start(5.0)
    t = _trip_time(w, mon, 0.5, 16.0)
    assert t is not None and 0.5 + 0.04 <= t <= 0.5 + 0.04 + 0.01 + 1 / 240 + 1e-9  # latency + one sample period
    w.time = 0.0
    mon = _monitor(w, noise_std=0.0, latency_s=0.0, min_force_limit=0.0)
    mon.start(5.0)
    t = _trip_time(w, mon, 0.5, 6.0)
    assert t is not None and t <= 0.5 + 0.01 + 1e-9


def test_the_estimate_is_noisy_at_its_std_and_deterministic_per_seed() -> None:
    def samples(seed: int) -> list[tuple[float, float, float]]:
        w = _World()
        mon = _monitor(w, seed, latency_s=0.0)
        mon.start(1e9)
        out = []
        for k in range(2400):
            w.time = k / 240
            mon.tick()
            if mon.baseline is not None:
                out.append(mon.baseline)
                mon.baseline = None
        return out

    a, b, c = samples(3), samples(3), samples(4)
    assert a == b and a != c
    assert len(a) == pytest.approx(1000, abs=2)  # 100 Hz over 10 s
    assert np.std(np.asarray(a)) == pytest.approx(2.0, rel=0.1)


def test_external_force_sums_normal_and_friction_of_every_other_body() -> None:
    rows = ((0, 1, 2, 3, -1, (0, 0, 0), (0, 0, 0), (0.0, 0.0, 1.0), 0.0, 10.0, 2.0, (1.0, 0.0, 0.0), 1.0,
             (0.0, 1.0, 0.0)),
            (0, 1, 1, 3, 4, (0, 0, 0), (0, 0, 0), (0.0, 0.0, 1.0), 0.0, 99.0, 0.0, (1.0, 0.0, 0.0), 0.0,
             (0.0, 1.0, 0.0)))  # the second: the body with itself, not external
    assert external_force(rows, 1) == (2.0, 1.0, 10.0)


# --- the guard on the simulated arms -----------------------------------------------------------------------
def _robot(arm=None, seed: int = 0):  # noqa: ANN001
    cfg = load_config()
    if arm is not None:
        cfg = cfg.with_overrides(arm=arm)
    r = make_sim_robot(cfg, seed=seed)
    r.connect()
    r.activate()
    return r


def _press(r, start_z: float, end_z: float, speed: float, limit: float | None,  # noqa: ANN001
           mode: GripperMode = GripperMode.BASIC) -> tuple[list[float], float]:
    """Drives the palm straight down onto the box floor; the static force on the gripper at every tick of the move
    and for 0.3 s after it, and the guard's threshold."""
    w, arm, clock = r.extras["world"], r.arm, r.clock
    r.gripper.set_mode(mode)
    r.gripper.go_to(0, 255, 100)
    clock.sleep(0.8)
    cx, cy = w.workspace.center
    arm.teleport(GraspPose(cx, cy, w.table_z + start_z, 0.0))
    clock.sleep(0.2)
    arm.move_linear(cx, cy, w.table_z + end_z, speed=speed, force_limit=limit)
    ex = getattr(arm, "executor", arm)
    ex.reset_peak_static_force()
    threshold = ex.effort.limit
    forces, after = [], 0
    while after < int(0.3 * w.hz):
        clock.sleep(1.0 / w.hz)
        forces.append(static_normal_force(w, w.gripper_body))
        if not arm.is_moving() and not ex.guarding:
            after += 1
    return forces, threshold


def _check_bounds(r, forces: list[float], threshold: float, speed: float) -> None:  # noqa: ANN001
    """The bound: from the third contact step on, at most the capped drive, threshold + GUARD_DRIVE_MARGIN, plus
    1 N of solver slop: the guard (its latency included) stops the move before anything more. On the first two
    contact steps the rigid floor stops the hand's momentum, m v / dt on top of the drive (measured 1.4-1.7 times
    that in the first step, the rest in the second: an impulse that a real hand's compliance spreads out over
    milliseconds; no guard can act inside a physics step)."""
    w = r.extras["world"]
    ex = getattr(r.arm, "executor", r.arm)
    first = next(i for i, f in enumerate(forces) if f > 0.0)
    cap = threshold + GUARD_DRIVE_MARGIN
    impact = ex.drive.weight / 9.81 * speed * w.physics_hz
    assert max(forces[first:first + 2]) <= cap + 2.0 * impact
    assert max(forces[first + 2:]) <= cap + 1.0
    assert r.arm.last_stop == "force"
    assert max(forces[-int(0.1 * w.hz):]) < 1.0  # backed off: nothing pressed after the stop
    assert ex.peak_static_force == pytest.approx(max(forces), abs=1e-6)


@pytest.mark.parametrize(("start_z", "end_z", "speed", "limit"), [
    (0.16, 0.005, 0.05 / 0.3, None),  # the grasp's approach speed, to the lowest palm height, 60 N
    (0.125, 0.005, 0.05 / 0.3, None),  # starting just above the floor contact
    (0.125, 0.112, 0.05 / 0.3, None),  # ending 4 mm past the contact: the press happens while the move settles
    (0.16, 0.005, 0.05, 5.0),  # the scan's descent at its 5 N (floored at 15 N)
])
def test_a_guarded_move_on_the_wrist_never_presses_the_floor_past_its_limit(start_z, end_z, speed, limit) -> None:
    r = _robot()
    try:
        forces, threshold = _press(r, start_z, end_z, speed, limit)
        assert threshold == (60.0 if limit is None else 15.0)
        _check_bounds(r, forces, threshold, speed)
    finally:
        r.safe_stop()
        r.close()


def test_the_guard_is_on_while_the_move_settles() -> None:
    r = _robot()
    try:
        w, arm, clock = r.extras["world"], r.arm, r.clock
        cx, cy = w.workspace.center
        arm.teleport(GraspPose(cx, cy, w.table_z + 0.16, 0.0))
        clock.sleep(0.2)
        arm.move_linear(cx, cy, w.table_z + 0.15, speed=0.1)
        seen = []
        while arm.is_moving():
            seen.append((bool(arm._segments), arm.guarding))  # noqa: SLF001 - the segment's end, from outside
            clock.sleep(1.0 / w.hz)
        assert (False, True) in seen  # settling, still guarded
        wait_until(clock, lambda: not arm.guarding, 0.5, what="the guard's end")
        assert arm.last_stop == "done"
        assert arm.pose().z == pytest.approx(w.table_z + 0.15, abs=1e-3)
    finally:
        r.safe_stop()
        r.close()


def test_a_guarded_move_on_the_simulated_fetch_never_presses_the_floor_past_its_limit() -> None:
    r = _robot(SimFetchArmConfig(start="home"))
    try:
        w = r.extras["world"]
        r.arm.move_to(GraspPose(0.70, 0.0, w.table_z + 0.16, 0.0))
        wait_until(r.clock, lambda: not r.arm.is_moving(), 30.0, what="the move")
        forces, threshold = _press(r, 0.16, 0.005, 0.05 / 0.3, None)
        _check_bounds(r, forces, threshold, 0.05 / 0.3)
    finally:
        r.safe_stop()
        r.close()


def test_the_effort_noise_comes_from_the_session_seed() -> None:
    def noise(seed: int) -> list[list[float]]:
        r = make_sim_robot(load_config(), seed=seed)
        try:
            return [r.arm.effort._noise_row() for _ in range(4)]  # noqa: SLF001
        finally:
            r.close()

    assert noise(1) == noise(1) and noise(1) != noise(2)


def test_the_options_reach_the_estimate() -> None:
    cfg = load_config()
    r = make_sim_robot(cfg.with_overrides(arm=replace(cfg.arm, effort_noise_std=0.5, effort_latency_s=0.02,
                                                      effort_rate_hz=50.0, min_force_limit=8.0)))
    try:
        e = r.arm.effort
        assert (e.noise_std, e.latency_s, e.rate_hz, e.min_force_limit) == (0.5, 0.02, 50.0, 8.0)
    finally:
        r.close()


def test_transit_height_is_the_workspace_s_not_the_object_s() -> None:
    r = _robot()
    try:
        w, arm = r.extras["world"], r.arm
        want = workspace_transit_z(w.workspace, float(r.arm.cfg.transit_height), FINGER_REACH,
                                   float(r.arm.safety.max_palm_height))
        empty = arm.transit_z()
        spec = next(o for o in load_object_set("train").objects if o.name == "wood-post")  # type: ignore[attr-defined]
        w.place_object(spec, 0.70, 0.0, 0.0)
        assert arm.transit_z() == empty == pytest.approx(want)
        # the fingertips clear the tallest object the box is specified for
        assert want - FINGER_REACH >= w.table_z + float(w.workspace.max_object_height) - 1e-9
        assert math.isclose(want, w.table_z + float(w.workspace.max_object_height) + FINGER_REACH + 0.02)
    finally:
        r.safe_stop()
        r.close()
