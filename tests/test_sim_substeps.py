"""Control ticks of several physics steps (``physics.substeps``, issue 15): what must not move with them.

The default world runs pybullet and its devices (gripper controller, wrist, fingertip sensors) and clock at 240 Hz;
with ``physics: {substeps: 2}`` the devices and the clock run at 120 Hz. These tests check, at 2 sub-steps and at 1
(the devices at every physics step, as before), that the sensors still sample at exactly k / 100 s, interpolated
between the ticks around each sample; that the fingers stop at their end-stops (the closing runs at the physics
rate); and that a grasped box stays held.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import BOX

from gws.app.config import load_config
from gws.description.hand import FINGER_REACH
from gws.hal.types import GraspPose, GripperMode
from gws.sim_backend.finger_control import _LIMITS
from gws.sim_backend.sim_robot import make_sim_robot
from gws.skills.interaction import run_grasp


def _robot(substeps: int, **sensors):
    cfg = load_config().with_overrides(physics={"substeps": substeps})
    if sensors:
        cfg = cfg.with_overrides(sensors=sensors)
    r = make_sim_robot(cfg, seed=1)
    r.connect()
    return r, cfg


@pytest.mark.parametrize("substeps, hz", [(None, 240), (2, 120)])
def test_the_ticks_run_at_the_physics_rate_by_default_and_at_half_of_it_with_2_substeps(substeps, hz) -> None:
    r, _ = _robot(load_config().physics.substeps if substeps is None else substeps)
    try:
        w = r.extras["world"]
        assert (w.physics_hz, w.substeps, w.hz) == (240, 240 // hz, hz)
        assert w.client.getPhysicsEngineParameters()["fixedTimeStep"] == pytest.approx(1 / 240)
    finally:
        r.extras["world"].close()


@pytest.mark.parametrize("substeps", [2, 1])
def test_samples_are_interpolated_between_the_ticks_around_them(substeps: int) -> None:
    """With the raw force replaced by the world time (a ramp), each sample reads its own time k / 100 s: it
    is interpolated between the two ticks that bracket it (1 or 2 ticks per sample at 120 Hz), not held."""
    r, _ = _robot(substeps, noise_std=0.0, bias_std=0.0, quantization=0.0, lowpass_hz=0.0)
    try:
        w = r.extras["world"]
        sensors = r.sensors
        sensors._raw = lambda: [w.time] * 9  # noqa: SLF001 - the ramp in place of the contact forces
        sensors._prev_raw = sensors._raw()
        sensors.read()
        r.clock.sleep(0.5)
        samples = sensors.read()
        t = np.array([s.t for s in samples])
        assert np.array_equal(t, np.round(t * 100) / 100) and np.all(np.diff(np.round(t * 100)) == 1)
        assert len(t) == 51 and t[0] == 0.0  # 0.00 .. 0.50 (sample 0 falls due at the first tick)
        fx = np.array([s.values[1] for s in samples], dtype=np.float64)
        assert np.abs(fx - t).max() < 1e-6  # float32 of the sample's own time
    finally:
        r.extras["world"].close()


@pytest.mark.parametrize("substeps", [2, 1])
def test_closing_on_nothing_stops_at_the_end_stops(substeps: int) -> None:
    """The closing runs at the physics rate whatever the tick: at full speed no phalanx passes its upper limit
    by more than 0.02 rad (0.012-0.015 at most, the distal in wide mode, at 1 and at 2 sub-steps; with the
    closing once per 120 Hz tick the distal overshot by 0.025 rad), and every finger ends at 255 in each
    mode."""
    r, _ = _robot(substeps)
    try:
        r.activate()
        r.clock.sleep(0.5)
        w, g = r.extras["world"], r.gripper
        worst = [0.0]

        def watch() -> None:
            q = [s[0] for s in w.client.getJointStates(g.controller._bid, g.controller._all_joints)]  # noqa: SLF001
            worst[0] = max(worst[0], max(q[i] - _LIMITS[i % 3] for i in range(9)))

        w.add_post_step(watch)
        for mode in (GripperMode.BASIC, GripperMode.PINCH, GripperMode.WIDE):
            g.set_mode(mode)
            r.clock.sleep(0.5)
            g.go_to(255, 255, 255)
            r.clock.sleep(3.0)  # closing on nothing at 110 mm/s takes about 2.44 s
            assert g.status().positions == (255, 255, 255)
            g.go_to(0)
            r.clock.sleep(1.0)
            assert max(g.status().positions) <= 5
        assert worst[0] < 0.02
    finally:
        r.extras["world"].close()


@pytest.mark.parametrize("substeps", [2, 1])
def test_a_lifted_box_stays_held(substeps: int) -> None:
    """The grasp of the interaction tests, lifted and then held 2 s longer: the box stays in the hand (lifted,
    touching only the gripper), slides less than 1 cm (4.3 mm at 2 sub-steps, 5.7 mm at 1, when written), and
    the pads keep feeling it."""
    r, cfg = _robot(substeps)
    try:
        r.activate()
        r.clock.sleep(0.3)
        w = r.extras["world"]
        cx, cy = w.workspace.center
        w.place_object(BOX, cx, cy, 0.2)
        r.clock.sleep(0.3)
        rec = run_grasp(r, GraspPose(cx, cy, w.table_z + FINGER_REACH + 0.018, 0.2 + math.pi / 2), GripperMode.BASIC,
                        cfg.grasp, lambda: w.object_lifted(cfg.grasp.success_height), release=False)
        assert rec.success
        z0 = w.object_pose()[0][2]
        r.sensors.read()
        r.clock.sleep(2.0)
        assert w.object_lifted(cfg.grasp.success_height)
        assert z0 - w.object_pose()[0][2] < 0.01
        held = np.array([s.values[0::4] for s in r.sensors.read()])
        assert len(held) == 200 and held.sum(axis=1).min() > 5.0  # N on the three pads, every sample
    finally:
        r.safe_stop()
        r.extras["world"].close()


def test_a_bound_method_is_unregistered_and_the_closing_sub_step_does_not_pile_up() -> None:
    """``remove_callback`` removes a bound method (a new object at each look-up: it compares equal, it is
    not the same); the gripper's closing callback runs only while a finger closes, once, grasp after grasp."""
    r, _ = _robot(2)
    try:
        w, g = r.extras["world"], r.gripper
        calls: list[int] = []

        class Device:
            def tick(self) -> None:
                calls.append(1)

        dev = Device()
        w.add_post_step(dev.tick)
        w.step(2)
        w.remove_callback(dev.tick)
        w.step(2)
        assert len(calls) == 2
        r.activate()
        r.clock.sleep(0.5)
        for _ in range(3):
            g.go_to(255)
            r.clock.sleep(0.1)
            assert w._sub.count(g.controller._control_closing) == 1  # noqa: SLF001 - closing: registered once
            r.clock.sleep(2.9)  # closing on nothing takes about 2.44 s (110 mm/s at the pad, every stage)
            assert g.status().positions == (255, 255, 255)
            assert g.controller._control_closing not in w._sub  # noqa: SLF001 - closed: gone
            g.go_to(0)
            r.clock.sleep(1.0)
    finally:
        r.extras["world"].close()
