"""Kinematics of our Fetch model: forward kinematics against poses worked out by hand from the C.2 numbers
and against pybullet on our URDF, IK round trips, the planar seed, joint limits, the URDF's numbers."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import pybullet as p
import pytest
from pybullet_utils.bullet_client import BulletClient

from gws.description.fetch import ARM, HOME, JOINTS, LINK_INERTIALS, STOW, TOOL_LENGTH, TORSO, fetch_urdf
from gws.hal.types import GraspPose
from gws.planners.kinematics import FetchKinematics, top_down
from gws.sim_backend.fetch_model import load_fetch, set_posture

# docs/hardware.md#kinematic-table, summed by hand: torso origin x, then pan 0.119525, lift 0.117, upper arm 0.219
# + 0.133,
# forearm 0.197 + 0.1245, wrist roll 0.1385; heights torso 0.37743 + pan 0.34858 + lift 0.06.
WRIST_AT_ZERO = (-0.086875 + 0.119525 + 0.117 + 0.219 + 0.133 + 0.197 + 0.1245 + 0.1385, 0.0,
                 0.37743 + 0.34858 + 0.06)
SHOULDER_LIFT = (-0.086875 + 0.119525 + 0.117, 0.37743 + 0.34858 + 0.06)  # (0.14965, 0.78601): C.2 derived


@pytest.fixture(scope="module")
def kin() -> FetchKinematics:
    return FetchKinematics(0.38, (0.08, 0.0))


def test_forward_kinematics_matches_poses_worked_out_from_the_urdf_numbers() -> None:
    k = FetchKinematics(0.0)
    wrist, r = k.wrist(np.zeros(7))
    np.testing.assert_allclose(wrist, WRIST_AT_ZERO, atol=1e-12)
    assert math.isclose(WRIST_AT_ZERO[0], 0.96165) and math.isclose(WRIST_AT_ZERO[2], 0.78601)
    np.testing.assert_allclose(r, np.eye(3), atol=1e-12)
    tool, _ = k.tool(np.zeros(7))
    np.testing.assert_allclose(tool, (WRIST_AT_ZERO[0] + TOOL_LENGTH, 0.0, WRIST_AT_ZERO[2]), atol=1e-12)
    # shoulder lift +90 deg points the arm straight down from the lift axis: 0.812 m to the wrist roll
    q = np.zeros(7)
    q[1] = math.pi / 2
    np.testing.assert_allclose(k.wrist(q)[0], (SHOULDER_LIFT[0], 0.0, SHOULDER_LIFT[1] - 0.812), atol=1e-12)
    # pan +90 deg swings it to +y about the pan axis (x = -0.086875 + 0.119525), the torso lifts it all
    k2 = FetchKinematics(0.3, (0.5, -0.2))
    q = np.zeros(7)
    q[0] = math.pi / 2
    pan_x = 0.5 - 0.086875 + 0.119525
    reach = WRIST_AT_ZERO[0] - (-0.086875 + 0.119525)
    np.testing.assert_allclose(k2.wrist(q)[0], (pan_x, -0.2 + reach, WRIST_AT_ZERO[2] + 0.3), atol=1e-12)
    # elbow +90 deg: the forearm (0.197 + 0.1245 + 0.1385 = 0.46 m to the wrist roll) hangs from the elbow
    q = np.zeros(7)
    q[3] = math.pi / 2
    elbow_x = -0.086875 + 0.119525 + 0.117 + 0.219 + 0.133
    np.testing.assert_allclose(k.wrist(q)[0], (elbow_x, 0.0, WRIST_AT_ZERO[2] - 0.46), atol=1e-12)


def test_numpy_kinematics_agree_with_pybullet_on_our_urdf(kin: FetchKinematics) -> None:
    c = BulletClient(connection_mode=p.DIRECT)
    try:
        body = load_fetch(c, kin.base_xy, kin.base_yaw, kin.torso_height, np.zeros(7), gripper_envelope=True)
        rng = np.random.default_rng(3)
        for _ in range(20):
            q = rng.uniform(kin.lower, kin.upper)
            set_posture(c, body, kin.torso_height, q)
            ls = c.getLinkState(body.body_id, body.wrist_link, computeForwardKinematics=True)
            pw, rw = kin.wrist(q)
            np.testing.assert_allclose(ls[4], pw, atol=1e-6)
            np.testing.assert_allclose(np.array(c.getMatrixFromQuaternion(ls[5])).reshape(3, 3), rw, atol=1e-6)
    finally:
        c.disconnect()


def test_urdf_carries_the_c2_limits_velocities_efforts_and_masses() -> None:
    c = BulletClient(connection_mode=p.DIRECT)
    try:
        body = load_fetch(c, (0.0, 0.0), 0.0, 0.0, np.zeros(7))
        by_name = {c.getJointInfo(body.body_id, j)[1].decode(): j for j in range(c.getNumJoints(body.body_id))}
        for spec in JOINTS:
            info = c.getJointInfo(body.body_id, by_name[spec.name])
            assert info[10] == pytest.approx(spec.effort) and info[11] == pytest.approx(spec.velocity)
            if spec.kind != "continuous":
                assert (info[8], info[9]) == pytest.approx((spec.lower, spec.upper))
            axis = [0.0, 0.0, 0.0]
            axis[spec.axis] = 1.0
            assert list(info[13]) == pytest.approx(axis)
            assert c.getDynamicsInfo(body.body_id, by_name[spec.name])[0] == pytest.approx(
                LINK_INERTIALS[spec.child].mass)
    finally:
        c.disconnect()
    links = {link.get("name"): link for link in ElementTree.fromstring(fetch_urdf()).iter("link")}
    for name, inertial in LINK_INERTIALS.items():  # the base too (pybullet reports a fixed base as massless)
        assert float(links[name].find("inertial/mass").get("value")) == pytest.approx(inertial.mass)


def test_urdf_text_is_the_same_in_every_process(tmp_path: Path) -> None:
    """The text is the cache key of the written URDF: it must not depend on set or dict order, which
    moves with the hash seed of the process."""
    script = ("import pathlib, sys; from gws.description.fetch import fetch_urdf; "
              "pathlib.Path(sys.argv[1]).write_text(fetch_urdf() + '\\0' + fetch_urdf(gripper_envelope=True))")
    here = fetch_urdf() + "\0" + fetch_urdf(gripper_envelope=True)
    for hash_seed in ("1", "2"):
        out = tmp_path / f"urdf_{hash_seed}.txt"
        subprocess.run([sys.executable, "-c", script, str(out)], env={**os.environ, "PYTHONHASHSEED": hash_seed},
                       check=True, capture_output=True, timeout=120)
        assert out.read_text() == here, f"PYTHONHASHSEED={hash_seed} gives another URDF"


def test_ik_round_trips_within_the_joint_limits(kin: FetchKinematics) -> None:
    rng = np.random.default_rng(7)
    solved = 0
    for _ in range(25):
        q_true = rng.uniform(kin.lower, kin.upper)
        pos, rot = kin.tool(q_true)
        q = kin.ik(pos, rot, rng.uniform(kin.lower, kin.upper), rng=rng, restarts=10)
        if q is None:
            continue
        solved += 1
        assert kin.within_limits(q)
        p2, r2 = kin.tool(q)
        assert np.linalg.norm(p2 - pos) < 2e-4
        assert np.linalg.norm(r2 - rot) < 3e-3
    assert solved >= 22  # postures drawn anywhere in the joint box, some of them hard to get back to


def test_top_down_grasps_over_the_box_are_reached_from_the_planar_seed(kin: FetchKinematics) -> None:
    """Every practical palm pose over the default box (palm centre 5 cm from the walls, from the lowest grasp
    to the scan hover) is reached by the elbow-up family: this is what base (0.08, 0) and torso 0.38 buy."""
    for x in np.linspace(0.55, 0.85, 4):
        for y in (-0.1, 0.1):
            for z in (0.725, 0.86, 0.99):
                for theta in (-2.5, 0.0, 1.7):
                    pose = GraspPose(float(x), y, z, theta)
                    q = kin.ik(np.array([x, y, z]), top_down(theta), kin.planar_seed(pose), restarts=0)
                    assert q is not None, pose
                    got = kin.grasp_pose(q)
                    assert abs(got.x - x) < 2e-4 and abs(got.z - z) < 2e-4
                    assert abs(math.remainder(got.theta - theta, 2 * math.pi)) < 2e-3
                    assert q[1] > ARM[1].lower + 0.01  # not pinned at the shoulder limit


def test_planar_seed_is_exact_where_the_arm_can_stay_in_its_pan_plane(kin: FetchKinematics) -> None:
    pose = GraspPose(0.70, 0.05, 0.95, 0.8)
    q = kin.planar_seed(pose)
    assert q[2] == 0.0 and q[4] == 0.0
    got = kin.grasp_pose(q)
    np.testing.assert_allclose(got.as_array(), pose.as_array(), atol=1e-9)


def test_unreachable_targets_give_none_and_limits_are_enforced(kin: FetchKinematics) -> None:
    assert kin.ik(np.array([2.0, 0.0, 1.0]), top_down(0.0), np.array(HOME), restarts=3) is None
    q = kin.clip(np.array([5.0, -3.0, 4.0, 3.0, -4.0, 3.0, 7.0]))
    assert kin.within_limits(q)
    assert q[2] == pytest.approx(4.0 - 2 * math.pi) and q[6] == pytest.approx(7.0 - 2 * math.pi)
    assert q[0] == ARM[0].upper and q[1] == ARM[1].lower
    assert kin.within_limits(np.array(STOW)) and kin.within_limits(np.array(HOME))
    with pytest.raises(ValueError):
        FetchKinematics(TORSO.upper + 0.01)


def test_jacobian_matches_finite_differences(kin: FetchKinematics) -> None:
    q = np.array(HOME) + 0.1
    jac, p0, r0 = kin.jacobian(q)
    eps = 1e-6
    for i in range(7):
        dq = np.zeros(7)
        dq[i] = eps
        p1, r1 = kin.tool(q + dq)
        np.testing.assert_allclose((p1 - p0) / eps, jac[:3, i], atol=1e-5)
        w = r1 @ r0.T  # small rotation: its skew part is omega * eps
        np.testing.assert_allclose(np.array([w[2, 1], w[0, 2], w[1, 0]]) / eps, jac[3:, i], atol=1e-5)
