"""The material model: physical ranges checked before anything spawns, the pads' compliance, what the
fingertips feel of a stiff and a soft class, and creep."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pybullet as p
import pytest
from pybullet_utils.bullet_client import BulletClient

from gws.app.config import load_config
from gws.hal.types import GraspPose, GripperMode
from gws.sim_backend.gripper_model import PAD_DAMPING, PAD_STIFFNESS, load_gripper
from gws.sim_backend.materials import (
    CREEP_RELEASE_S,
    MATERIALS,
    RANGES,
    Material,
    MaterialError,
    attach_creep,
    material_from_mapping,
    material_of,
)
from gws.sim_backend.object_set import ObjectSetError, load_object_set

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "bench"))
import bench_material  # noqa: E402


def _set(tmp_path: Path, material: str) -> Path:
    path = tmp_path / "m.yaml"
    path.write_text("name: m\nobjects:\n  - {name: blk, primitive: {shape: box, size: [0.06, 0.06, 0.08]}, "
                    f"material: {material}, mass: 0.2}}\n")
    return path


# --- data that can be checked ---------------------------------------------------------------------------
def test_every_class_lies_in_its_physical_range_and_damping_is_small():
    for m in MATERIALS.values():
        for key, (lo, hi, _) in RANGES.items():
            assert lo <= getattr(m, key) <= hi, (m.name, key)
        # damping is the material's loss, not what stops a finger: far below the 300-1000 N s/m that set peaks
        assert m.contact_damping < 10.0, m.name
    stiff = [MATERIALS[n].contact_stiffness for n in ("metal", "glass", "ceramic")]
    assert min(stiff) >= 1e6 > MATERIALS["wood"].contact_stiffness > MATERIALS["hard_plastic"].contact_stiffness
    assert MATERIALS["hard_plastic"].contact_stiffness > MATERIALS["elastic_plastic"].contact_stiffness
    assert MATERIALS["elastic_plastic"].contact_stiffness > MATERIALS["stuffed_fabric"].contact_stiffness
    assert {n for n, m in MATERIALS.items() if m.creep > 0} == {"elastic_plastic", "stuffed_fabric"}


def test_a_material_out_of_range_is_refused_in_one_line():
    with pytest.raises(MaterialError, match=r"^contact_damping = 1000\.0 is out of its physical range: expected "
                                            r"a number in \[0, 200\]"):
        Material("bad", 0.5, 0.0, 0.0, 0.0, 1e5, 1000.0, 1000.0)
    assert material_from_mapping("wood") is MATERIALS["wood"]
    soft = material_from_mapping({"class": "wood", "contact_stiffness": 4e5, "creep": 0.1})
    assert (soft.name, soft.contact_stiffness, soft.creep, soft.lateral_friction) == ("wood", 4e5, 0.1, 0.7)


@pytest.mark.parametrize(("material", "pattern"), [
    ("{class: wood, contact_stiffness: 5e7}",
     r"m\.yaml: objects\[0\]\.material\.contact_stiffness = 50000000\.0 is out of its physical range "
     r"\(object 'blk'\): expected a number in \[100, 1e\+07\] \(N/m"),
    ("{class: elastic_plastic, contact_damping: 500}",
     r"objects\[0\]\.material\.contact_damping = 500 is out of its physical range .*\[0, 200\]"),
    ("{class: stuffed_fabric, creep: 0.95}", r"objects\[0\]\.material\.creep = 0\.95 .*\[0, 0\.9\]"),
    ("{class: stuffed_fabric, creep_s: 0.001}", r"objects\[0\]\.material\.creep_s = 0\.001 .*\[0\.05, 30\]"),
    ("{class: wood, stiffness: 4.0e+5}", r"objects\[0\]\.material\.stiffness = 400000\.0 is an unknown key"),
    ("{contact_stiffness: 4.0e5}", r"objects\[0\]\.material\.class = None is missing"),
    ("{class: rubber}", r"objects\[0\]\.material\.class = 'rubber' is an unknown material"),
    ("{class: wood, creep: yes}", r"objects\[0\]\.material\.creep = True is not a number"),
])
def test_object_set_material_overrides_are_checked_before_anything_spawns(tmp_path, material, pattern):
    with pytest.raises(ObjectSetError, match=pattern) as e:
        load_object_set(_set(tmp_path, material))
    assert "\n" not in str(e.value)


def test_an_override_reaches_the_spawned_body(tmp_path):
    from gws.sim_backend.spawn import spawn_object

    spec = load_object_set(_set(tmp_path, "{class: hard_plastic, contact_stiffness: 5.0e4}")).objects[0]
    assert spec.material == "hard_plastic" and material_of(spec).contact_stiffness == 5e4
    assert load_object_set(_set(tmp_path, "hard_plastic")).objects[0].material_params is None
    c = BulletClient(p.DIRECT)
    try:
        body = spawn_object(c, spec, 0.7, 0.0, 0.0, 0.72).body_id
        info = c.getDynamicsInfo(body, -1)
        assert info[9] == pytest.approx(5e4) and info[8] == pytest.approx(MATERIALS["hard_plastic"].contact_damping)
        hand = load_gripper(c, (0.0, 0.0, 1.0))
        for pad in hand.pad_links:
            assert c.getDynamicsInfo(hand.body_id, pad)[9] == pytest.approx(PAD_STIFFNESS)
            assert c.getDynamicsInfo(hand.body_id, pad)[8] == pytest.approx(PAD_DAMPING)
    finally:
        c.disconnect()


def test_creep_relaxes_the_stiffness_of_soft_classes_only():
    fabric, metal = MATERIALS["stuffed_fabric"], MATERIALS["metal"]
    ks = [fabric.stiffness_at(t) for t in (0.0, 0.25, 0.5, 1.0, 3.0)]
    assert ks[0] == fabric.contact_stiffness and all(a > b for a, b in zip(ks, ks[1:], strict=False))
    assert ks[-1] == pytest.approx(fabric.contact_stiffness * (1 - fabric.creep), rel=0.01)
    assert metal.stiffness_at(3.0) == metal.contact_stiffness


# --- what the fingertips feel (one grasp each on a 6 x 6 x 8 cm box of 0.2 kg) ----------------------------
@pytest.fixture(scope="module")
def bench():
    from gws.app.sim_cli import GraspBench

    b = GraspBench(load_config([]), seed=0)
    yield b
    b.close()


def _grasp(bench, tmp_path, material: str, creep: bool = True) -> tuple[dict, object]:
    spec = load_object_set(_set(tmp_path, material)).objects[0]
    creep_model = attach_creep(bench.world) if creep else None
    bench.world.place_object(spec, 0.7, 0.0, 0.3)
    bench.robot.clock.sleep(0.25)
    z = float(bench.policy.nominal_z(0.08))
    record = bench.grasp(GraspPose(0.7, 0.0, z, 0.0), GripperMode.BASIC)
    assert record.reachable
    return bench_material.features(record), creep_model


@pytest.mark.xfail(strict=True, reason="the fabric's 2-10 N rise now spans 5 samples (the shared motor), but the "
                                       "metal box's rise (4-6 samples) is the light box kicked away by the first "
                                       "pad, the force waiting for the other fingers: it measures the box's "
                                       "travel, not its stiffness (docs/sim-physics.md#contact-parameters-and-"
                                       "materials)")
def test_the_force_rises_slower_and_peaks_lower_on_a_soft_class(bench, tmp_path):
    metal, _ = _grasp(bench, tmp_path, "metal")
    fabric, _ = _grasp(bench, tmp_path, "stuffed_fabric")
    plastic, _ = _grasp(bench, tmp_path, "hard_plastic")
    assert fabric["rise_samples"] >= 3 * max(metal["rise_samples"], 1.0), (metal, fabric)
    assert metal["peak"] > plastic["peak"] > fabric["peak"], (metal, plastic, fabric)
    assert metal["peak"] < 80.0  # the impact no longer dominates: damping used to add 120-400 N


def test_creep_lowers_the_held_force_of_a_soft_class(bench, tmp_path):
    crept, model = _grasp(bench, tmp_path, "stuffed_fabric")
    bench.robot.clock.sleep(CREEP_RELEASE_S + 0.1)  # the dropped box falls free of the opened fingers, then recovers
    assert model is not None and model.stiffness == MATERIALS["stuffed_fabric"].contact_stiffness  # released: recovered
    elastic, _ = _grasp(bench, tmp_path, "{class: stuffed_fabric, creep: 0.0}")
    assert crept["settled"] < 0.9 * elastic["settled"], (crept, elastic)
    assert np.isfinite(crept["hold"]) and crept["relax"] < elastic["relax"]
