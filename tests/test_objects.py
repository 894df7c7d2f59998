"""Object sets, materials and spawning (sim_backend/object_set.py, spawn.py, mass.py, materials.py, object_sets/)."""

from __future__ import annotations

import dataclasses
import math
import textwrap
from pathlib import Path

import numpy as np
import pybullet
import pytest
from pybullet_utils.bullet_client import BulletClient

from gws.app.config import ConfigError
from gws.description.hand import HAND_OPENING, MASS_RANGE
from gws.sim_backend.materials import MATERIAL_NAMES, MATERIALS, Material, apply_material
from gws.sim_backend.object_set import (
    SHIPPED_DIR,
    ObjectSetError,
    ObjectSpec,
    load_object_set,
    reserved_random_urdf,
    shipped_sets,
)
from gws.sim_backend.spawn import spawn_object

FLOOR_Z = 0.72
BOX = (0.40, 0.30)
SHIPPED = ("train", "test", "set_a", "set_b", "validation")


@pytest.fixture()
def world():
    """A DIRECT client at the project's physics settings with a static floor whose top is FLOOR_Z."""
    client = BulletClient(connection_mode=pybullet.DIRECT)
    client.setGravity(0, 0, -9.81)
    client.setTimeStep(1.0 / 240.0)
    client.setPhysicsEngineParameter(numSolverIterations=50)
    slab = client.createCollisionShape(pybullet.GEOM_BOX, halfExtents=[1, 1, 0.05])
    floor = client.createMultiBody(0, slab, basePosition=[0.7, 0.0, FLOOR_Z - 0.05])
    yield client, floor
    client.disconnect()


def _angle(client: BulletClient, q0, q1) -> float:
    dq = client.getDifferenceQuaternion(q0, q1)
    return 2.0 * math.degrees(math.acos(min(1.0, abs(dq[3]))))


# --- the shipped sets -------------------------------------------------------------------------------------
def test_every_shipped_set_loads_with_the_right_counts():
    assert set(SHIPPED) <= set(shipped_sets())
    counts = {name: len(load_object_set(name)) for name in SHIPPED}
    assert counts == {"train": 52, "test": 20, "set_a": 10, "set_b": 10, "validation": 20}
    assert load_object_set("test.yaml").path == load_object_set("test").path == str(SHIPPED_DIR / "test.yaml")


def test_test_set_is_set_a_plus_set_b_with_tags():
    def key(spec: ObjectSpec):
        return dataclasses.replace(spec, source="", index=-1)

    a, b, test = load_object_set("set_a"), load_object_set("set_b"), load_object_set("test")
    assert all(s.set == "A" for s in a) and all(s.set == "B" for s in b)
    assert sorted(map(key, test), key=lambda s: s.name) == sorted(map(key, [*a, *b]), key=lambda s: s.name)
    assert [s.set for s in test].count("A") == 10 and [s.set for s in test].count("B") == 10
    assert all(s.set is None for s in load_object_set("train"))


def test_no_reserved_random_urdfs_anywhere():
    for name in SHIPPED:
        text = (SHIPPED_DIR / f"{name}.yaml").read_text()
        assert reserved_random_urdf(text) is None, name
        for spec in load_object_set(name):
            for path in (spec.urdf or "", spec.urdf_path or ""):
                assert reserved_random_urdf(path) is None, spec.name


def test_a_users_set_may_name_the_held_out_random_urdfs(tmp_path):
    """900-999 are held out from the project's own sets, not forbidden to users."""
    path = tmp_path / "mine.yaml"
    path.write_text(_set_text(_obj(name="a", urdf="pybullet_data:random_urdfs/950/950.urdf", material="wood")))
    (spec,) = load_object_set(path)
    assert reserved_random_urdf(spec.urdf_path) == 950


def test_train_and_test_are_disjoint():
    train, test = load_object_set("train"), load_object_set("test")
    assert not set(train.names) & set(test.names)

    def source(spec: ObjectSpec):
        if spec.urdf_path:
            return ("urdf", Path(spec.urdf_path).resolve().as_posix())
        return ("primitive", repr(sorted(spec.primitive.items())), spec.scale)

    assert not {source(s) for s in train} & {source(s) for s in test}


def test_all_seven_materials_in_train_and_in_test():
    assert len(MATERIAL_NAMES) == 7
    for name in ("train", "test", "validation"):
        assert {s.material for s in load_object_set(name)} == set(MATERIAL_NAMES), name
    for name in ("set_a", "set_b"):
        assert len({s.material for s in load_object_set(name)}) >= 5, name
    for half in ("A", "B"):  # each half of the validation set spans all seven
        assert {s.material for s in load_object_set("validation") if s.set == half} == set(MATERIAL_NAMES), half


# --- object identity: the sets kept apart (sim_backend/object_identity.py) -------------------------------------
def test_the_validation_set_is_a_hard_and_an_easy_half_disjoint_from_train_and_test():
    from gws.sim_backend.object_identity import identities, matches

    val, train, test = (load_object_set(n) for n in ("validation", "train", "test"))
    assert [s.set for s in val].count("A") == 10 and [s.set for s in val].count("B") == 10
    assert any(s.urdf and "folding_ruler" in s.urdf for s in val if s.set == "A")  # a jointed object
    ids = identities(val)
    assert not set(val.names) & (set(train.names) | set(test.names))
    # by mesh checksum (any scale) ...
    for other in (train, test):
        assert not {h for i in ids for h in i.checksums} & {h for i in identities(other) for h in i.checksums}
    # ... by primitive shape, size and material, by near-twin and by the same collision geometry
    assert matches(val, train) == [] and matches(val, test) == []
    assert all(i.reserved is None for i in ids)
    primitives = [i for i in ids if i.shape is not None]
    assert len(primitives) >= 8  # the primitive comparison is not vacuous


def test_the_twin_finder_finds_exactly_the_test_sets_near_twins_of_training():
    from gws.sim_backend.object_identity import near_twins, overlaps

    train, test = load_object_set("train"), load_object_set("test")
    assert overlaps(test, train) == []
    found = {(m.a, m.b, m.kind) for m in near_twins(test, train)}
    assert found == {("soft-ball", "rubber-ball", "near_twin"),       # 3.5 vs 3.0 cm elastic spheres
                     ("glass-jar", "glass-vial", "near_twin"),        # 9 cm glass cylinders, r 3 vs 2.5 cm
                     ("glass-bauble", "ceramic-ball", "same_geometry"),  # sphere_small.urdf's 3 cm sphere
                     ("glass-bauble", "rubber-ball", "same_geometry")}


def test_identity_of_meshes_primitives_and_urdf_collision_shapes(tmp_path):
    from gws.sim_backend.object_identity import TWIN_TOLERANCE, compare, identity, matches, overlap_message

    def one(*objects: str, name: str = "s.yaml"):
        path = tmp_path / name
        path.write_text(_set_text(*objects))
        return load_object_set(path)

    train = load_object_set("train")
    # the same mesh at another scale is the same object; a URDF's single collision box is compared as a primitive
    mine = one(_obj(name="lump", urdf="pybullet_data:random_urdfs/053/053.urdf", scale="1.0", material="metal"),
               _obj(name="cube", urdf="pybullet_data:cube_small.urdf", material="glass"),
               _obj(name="box", primitive="{shape: box, size: [0.05, 0.06, 0.04]}", material="elastic_plastic"),
               _obj(name="stick", primitive="{shape: box, size: [0.018, 0.10, 0.018]}", material="wood", mass="0.05"))
    by = {(m.a, m.b): m.kind for m in matches(mine, train)}
    assert by[("lump", "random-053")] == "mesh"
    assert by[("cube", "metal-cube")] == "mesh"  # cube_small.urdf's cube.obj
    assert by[("cube", "glass-cube")] == "primitive"  # its collision box: 5 cm, glass, as glass-cube
    assert by[("box", "rubber-block")] == "near_twin"  # 5x6x4 vs 6x6x4 cm elastic: 16.7 % apart
    assert by[("stick", "wood-stick")] == "primitive"  # block.urdf's collision box, wood: a box on any face
    assert len(by) == 5
    message = overlap_message(mine, train)
    assert message is not None and "3 object(s) shared" in message and "\n" not in message
    # the tolerance: 17 % apart is a twin, 18 % is not
    ids = [identity(s) for s in one(_obj(name="a", primitive="{shape: sphere, radius: 0.05}", material="wood"),
                                    _obj(name="b", primitive="{shape: sphere, radius: 0.0415}", material="wood"),
                                    _obj(name="c", primitive="{shape: sphere, radius: 0.041}", material="wood"),
                                    name="t.yaml")]
    assert TWIN_TOLERANCE == 0.175
    assert compare(ids[0], ids[1]).kind == "near_twin" and compare(ids[0], ids[2]) is None


def test_every_shipped_object_spawns_rests_and_fits(world):
    client, _floor = world
    cx, cy = 0.70, 0.0
    for name in ("train", "test", "validation"):
        for spec in load_object_set(name):
            obj = spawn_object(client, spec, cx, cy, 0.7, FLOOR_Z)
            where = f"{name}:{spec.name}"
            pos0, q0 = client.getBasePositionAndOrientation(obj.body_id)
            assert pos0[2] == pytest.approx(obj.rest_z)
            # starts touching the floor: the exact lowest point is on it
            gap = min(c[8] for c in client.getClosestPoints(obj.body_id, _floor, 0.05))
            assert abs(gap) < 1e-3, (where, gap)
            # fits the hand and the box, sensible mass
            narrow = min(obj.extents[0], obj.extents[1])
            assert narrow <= HAND_OPENING - 0.01, where
            assert 0.005 < obj.height <= 0.15, where
            assert 2 * obj.radius < min(BOX) - 0.05, where
            assert obj.extents[0] <= 0.16 and obj.extents[1] <= 0.16, (where, obj.extents)
            assert MASS_RANGE[0] - 1e-9 <= obj.mass <= MASS_RANGE[1], (where, obj.mass)
            links = [-1, *range(client.getNumJoints(obj.body_id))]  # a jointed object's links share the mass
            assert sum(client.getDynamicsInfo(obj.body_id, k)[0] for k in links) == pytest.approx(obj.mass, rel=1e-6)
            for _ in range(120):
                client.stepSimulation()
            pos, q = client.getBasePositionAndOrientation(obj.body_id)
            gap = min(c[8] for c in client.getClosestPoints(obj.body_id, _floor, 0.05))
            assert gap > -0.005, (where, "fell through", gap)
            assert abs(pos[2] - obj.rest_z) < 0.01, (where, "sank or rose", pos[2] - obj.rest_z)
            assert math.hypot(pos[0] - cx, pos[1] - cy) < 0.01, (where, "rolled away")
            assert _angle(client, q0, q) < 15.0, (where, "tipped over")
            lin, _ = client.getBaseVelocity(obj.body_id)
            assert np.linalg.norm(lin) < 0.05, (where, "still moving")
            client.removeBody(obj.body_id)


def test_spawn_places_at_xy_with_yaw(world):
    client, _ = world
    spec = load_object_set("set_b").by_name("wood-box")
    obj = spawn_object(client, spec, 0.62, -0.05, 0.5, FLOOR_Z)
    pos, q = client.getBasePositionAndOrientation(obj.body_id)
    assert pos[:2] == pytest.approx((0.62, -0.05))
    assert client.getEulerFromQuaternion(q)[2] == pytest.approx(0.5)
    assert obj.rest_z == pytest.approx(FLOOR_Z + 0.04)
    assert obj.height == pytest.approx(0.08, abs=1e-4)
    assert obj.radius == pytest.approx(math.hypot(0.025, 0.03), abs=1e-3)
    assert obj.mass == pytest.approx(MATERIALS["wood"].density * 0.05 * 0.06 * 0.08)


# --- a user's own set, with relative URDF paths -----------------------------------------------------------
def _write_cube_urdf(folder: Path, size: float) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    h = size / 2
    verts = [(x, y, z) for x in (-h, h) for y in (-h, h) for z in (-h, h)]
    faces = [(1, 3, 4, 2), (5, 6, 8, 7), (1, 2, 6, 5), (3, 7, 8, 4), (1, 5, 7, 3), (2, 4, 8, 6)]
    lines = [*(f"v {x} {y} {z}" for x, y, z in verts), *("f " + " ".join(map(str, f)) for f in faces)]
    obj = "\n".join(lines)
    (folder / "cube.obj").write_text(obj + "\n")
    (folder / "widget.urdf").write_text(textwrap.dedent("""\
        <robot name="widget">
          <link name="base">
            <inertial><mass value="1.0"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>
            <visual><geometry><mesh filename="cube.obj"/></geometry></visual>
            <collision><geometry><mesh filename="cube.obj"/></geometry></collision>
          </link>
        </robot>
        """))


def test_own_set_with_relative_urdf_loads_and_spawns(tmp_path, world):
    client, _ = world
    _write_cube_urdf(tmp_path / "parts", 0.05)
    (tmp_path / "mine.yaml").write_text(textwrap.dedent("""\
        name: mine
        objects:
          - name: widget
            urdf: parts/widget.urdf
            scale: 1.2
            material: wood
          - name: duck
            urdf: pybullet_data:duck_vhacd.urdf
            scale: 1.0
            material: hard_plastic
          - name: tall-box
            primitive: {shape: box, size: [0.05, 0.05, 0.12]}
            material: wood
            mass: 0.3
        """))
    s = load_object_set(tmp_path / "mine.yaml")
    assert s.name == "mine" and s.names == ("widget", "duck", "tall-box")
    assert s.by_name("widget").urdf_path == str((tmp_path / "parts" / "widget.urdf").resolve())
    widget = spawn_object(client, s.by_name("widget"), 0.7, 0.0, 0.0, FLOOR_Z)
    assert widget.volume_method == "mesh"
    assert widget.volume == pytest.approx(0.06 ** 3, rel=1e-6)          # closed cube mesh at scale 1.2
    assert widget.mass == pytest.approx(MATERIALS["wood"].density * 0.06 ** 3, rel=1e-6)
    assert widget.height == pytest.approx(0.06, abs=3e-3)           # + the 1 mm hull margin each side
    box = spawn_object(client, s.by_name("tall-box"), 0.6, 0.0, 0.0, FLOOR_Z)
    assert box.mass == pytest.approx(0.3) and box.rest_z == pytest.approx(FLOOR_Z + 0.06)
    duck = spawn_object(client, s.by_name("duck"), 0.8, 0.0, 0.0, FLOOR_Z)
    assert duck.volume_method == "mesh" and 0.1 < duck.mass < 0.3


# --- one clear error per problem --------------------------------------------------------------------------
GOOD = {"name": "ok", "primitive": "{shape: box, size: [0.05, 0.05, 0.05]}", "material": "wood"}


def _set_text(*objects: str) -> str:
    return "name: bad\nobjects:\n" + "".join(textwrap.indent(o, "  ") + "\n" for o in objects)


def _obj(**fields: str) -> str:
    lines = [f"{k}: {v}" for k, v in fields.items() if v is not None]
    return "- " + "\n  ".join(lines)


BAD_CASES = {
    "unknown material": (_obj(name="a", primitive=GOOD["primitive"], material="steel"),
                         ["objects[0].material", "'steel'", "metal, hard_plastic", "ceramic", "'a'"]),
    "unknown shape": (_obj(name="a", primitive="{shape: cone, radius: 0.02}", material="wood"),
                      ["objects[0].primitive.shape", "'cone'", "box, cylinder, sphere"]),
    "missing size": (_obj(name="a", primitive="{shape: box}", material="wood"),
                     ["objects[0].primitive.size", "None", "is missing"]),
    "negative size": (_obj(name="a", primitive="{shape: box, size: [0.05, -0.01, 0.05]}", material="wood"),
                      ["objects[0].primitive.size", "[0.05, -0.01, 0.05]", "> 0"]),
    "wrong length": (_obj(name="a", primitive="{shape: box, size: [0.05, 0.05]}", material="wood"),
                     ["objects[0].primitive.size", "[0.05, 0.05]", "list of 3"]),
    "negative radius": (_obj(name="a", primitive="{shape: sphere, radius: -0.02}", material="glass"),
                        ["objects[0].primitive.radius", "-0.02", "> 0"]),
    "cylinder key": (_obj(name="a", primitive="{shape: cylinder, radius: 0.02, size: 0.1}", material="glass"),
                     ["objects[0].primitive.size", "0.1", "radius, height"]),
    "both": (_obj(name="a", urdf="pybullet_data:duck_vhacd.urdf", primitive=GOOD["primitive"],
                  material="wood"),
             ["objects[0].urdf", "duck_vhacd.urdf", "exactly one of urdf or primitive"]),
    "neither": (_obj(name="a", material="wood"),
                ["objects[0].urdf/primitive", "exactly one of urdf or primitive"]),
    "missing urdf": (_obj(name="a", urdf="parts/nothing.urdf", material="wood"),
                     ["objects[0].urdf", "'parts/nothing.urdf'", "does not exist", "an existing URDF file"]),
    "unknown key": (_obj(name="a", primitive=GOOD["primitive"], material="wood", colour="red"),
                    ["objects[0].colour", "'red'", "is an unknown key", "material"]),
    "too heavy": (_obj(name="a", primitive="{shape: box, size: [0.1, 0.1, 0.1]}", material="metal"),
                  ["objects[0].mass", "2.700 kg", "explicit mass"]),
    "mass range": (_obj(name="a", primitive=GOOD["primitive"], material="wood", mass="3.0"),
                   ["objects[0].mass", "3.0", "[0.05, 1.0]"]),
    "too wide": (_obj(name="a", primitive="{shape: box, size: [0.2, 0.18, 0.03]}", material="stuffed_fabric",
                      mass="0.2"),
                 ["objects[0].primitive", "hand opening"]),
    "bad set tag": (_obj(name="a", primitive=GOOD["primitive"], material="wood", set="C"),
                    ["objects[0].set", "'C'", "A (harder) or B"]),
}


@pytest.mark.parametrize("case", sorted(BAD_CASES))
def test_each_problem_gives_one_clear_error(tmp_path, case):
    text, expected = BAD_CASES[case]
    path = tmp_path / "bad.yaml"
    path.write_text(_set_text(text))
    with pytest.raises(ObjectSetError) as info:
        load_object_set(path)
    message = str(info.value)
    assert isinstance(info.value, ConfigError)
    assert str(path) in message, message
    for part in expected:
        assert part in message, (part, message)


def test_duplicate_name_error(tmp_path):
    obj = _obj(name="twin", primitive=GOOD["primitive"], material="wood")
    path = tmp_path / "dup.yaml"
    path.write_text(_set_text(obj, obj))
    pattern = r"objects\[1\]\.name = 'twin' is a duplicate.*objects\[0\]"
    with pytest.raises(ObjectSetError, match=pattern) as info:
        load_object_set(path)
    assert str(path) in str(info.value) and info.value.index == 1 and info.value.object_name == "twin"


def test_file_level_errors(tmp_path):
    with pytest.raises(ObjectSetError, match="does not exist"):
        load_object_set(tmp_path / "missing.yaml")
    with pytest.raises(ObjectSetError, match="set_a, set_b, test, train"):
        load_object_set("no_such_set")
    bad = tmp_path / "broken.yaml"
    bad.write_text("name: x\nobjects: [\n  - {name: a\n")
    with pytest.raises(ObjectSetError, match=r"broken\.yaml.*not valid YAML at line"):
        load_object_set(bad)
    top = tmp_path / "top.yaml"
    top.write_text("name: x\nthings: 3\nobjects:\n  - {name: a, primitive: {shape: sphere, radius: 0.03}, "
                   "material: glass}\n")
    with pytest.raises(ObjectSetError, match=r"top\.yaml: things = 3 is an unknown key: expected one of"):
        load_object_set(top)
    empty = tmp_path / "empty.yaml"
    empty.write_text("name: x\n")
    with pytest.raises(ObjectSetError, match=r"objects = None is missing"):
        load_object_set(empty)


def test_spawn_rejects_a_mesh_too_big_for_the_hand(tmp_path, world):
    client, _ = world
    (tmp_path / "big.yaml").write_text(
        "name: big\nobjects:\n  - {name: huge-duck, urdf: 'pybullet_data:duck_vhacd.urdf', scale: 3.0, "
        "material: stuffed_fabric, mass: 0.5}\n")
    spec = load_object_set(tmp_path / "big.yaml").objects[0]
    n = client.getNumBodies()
    with pytest.raises(ObjectSetError, match=r"big\.yaml: objects\[0\]\.urdf = .*huge-duck.*hand opening"):
        spawn_object(client, spec, 0.7, 0.0, 0.0, FLOOR_Z)
    assert client.getNumBodies() == n


# --- materials --------------------------------------------------------------------------------------------
def test_materials_are_ordered_as_a_hand_feels_them():
    assert set(MATERIALS) == set(MATERIAL_NAMES)
    glass, fabric, metal = MATERIALS["glass"], MATERIALS["stuffed_fabric"], MATERIALS["metal"]
    elastic = MATERIALS["elastic_plastic"]
    assert glass.lateral_friction == min(m.lateral_friction for m in MATERIALS.values())
    assert fabric.lateral_friction == max(m.lateral_friction for m in MATERIALS.values())
    assert fabric.contact_stiffness == min(m.contact_stiffness for m in MATERIALS.values())
    assert glass.contact_stiffness == max(m.contact_stiffness for m in MATERIALS.values())
    assert fabric.contact_stiffness < elastic.contact_stiffness < MATERIALS["hard_plastic"].contact_stiffness
    assert fabric.density == min(m.density for m in MATERIALS.values())
    assert metal.density == max(m.density for m in MATERIALS.values())
    assert len({(m.lateral_friction, m.contact_stiffness) for m in MATERIALS.values()}) == 7
    with pytest.raises(ValueError):
        Material("bad", -1, 0, 0, 0, 1, 1, 1)


def test_apply_material_sets_base_and_links(world):
    client, _ = world
    col = client.createCollisionShape(pybullet.GEOM_BOX, halfExtents=[0.02] * 3)
    body = client.createMultiBody(0.1, col, basePosition=[0, 0, 2], linkMasses=[0.1],
                                  linkCollisionShapeIndices=[col],
                                  linkVisualShapeIndices=[-1], linkPositions=[[0.1, 0, 0]],
                                  linkOrientations=[[0, 0, 0, 1]], linkInertialFramePositions=[[0, 0, 0]],
                                  linkInertialFrameOrientations=[[0, 0, 0, 1]], linkParentIndices=[0],
                                  linkJointTypes=[pybullet.JOINT_FIXED], linkJointAxis=[[0, 0, 1]])
    apply_material(client, body, MATERIALS["glass"])
    for link in (-1, 0):
        info = client.getDynamicsInfo(body, link)
        assert info[1] == pytest.approx(0.3)                      # lateral friction
        assert info[5] == pytest.approx(0.4)                      # restitution
        glass = MATERIALS["glass"]
        assert info[9] == pytest.approx(glass.contact_stiffness)               # stiffness
        assert info[8] == pytest.approx(glass.contact_damping)                 # damping
    apply_material(client, body, MATERIALS["stuffed_fabric"], links=[0])
    assert client.getDynamicsInfo(body, 0)[1] == pytest.approx(1.1)
    assert client.getDynamicsInfo(body, -1)[1] == pytest.approx(0.3)


def test_soft_materials_give_softer_contacts(world):
    """The same 0.2 kg block sinks further into the floor as stuffed fabric than as glass."""
    client, floor = world
    sink = {}
    for name in ("glass", "hard_plastic", "stuffed_fabric"):
        spec = ObjectSpec(name=name, urdf=None, primitive={"shape": "box", "size": [0.05, 0.05, 0.05]},
                          scale=1.0, material=name, mass=0.2)
        obj = spawn_object(client, spec, 0.7, 0.0, 0.0, FLOOR_Z)
        for _ in range(120):
            client.stepSimulation()
        sink[name] = obj.rest_z - client.getBasePositionAndOrientation(obj.body_id)[0][2]
        client.removeBody(obj.body_id)
    assert sink["glass"] < sink["hard_plastic"] < sink["stuffed_fabric"]
    assert sink["stuffed_fabric"] > 1.5e-4 and sink["stuffed_fabric"] > 10 * sink["glass"]


def test_spawn_after_reset_simulation_still_rests_exactly(world):
    """The cached plane shapes die with resetSimulation; spawning must notice and still be exact."""
    client, _ = world
    spec = load_object_set("set_b").by_name("duck")
    first = spawn_object(client, spec, 0.7, 0.0, 0.0, FLOOR_Z)
    client.resetSimulation()
    slab = client.createCollisionShape(pybullet.GEOM_BOX, halfExtents=[1, 1, 0.05])   # reuses shape id 0
    client.createCollisionShape(pybullet.GEOM_SPHERE, radius=0.01)
    floor = client.createMultiBody(0, slab, basePosition=[0.7, 0.0, FLOOR_Z - 0.05])
    again = spawn_object(client, spec, 0.7, 0.0, 0.0, FLOOR_Z)
    assert again.rest_z == pytest.approx(first.rest_z, abs=1e-6)
    gap = min(c[8] for c in client.getClosestPoints(again.body_id, floor, 0.05))
    assert abs(gap) < 1e-3


def test_what_only_a_spawn_can_check_fails_when_the_set_is_checked_naming_the_object(tmp_path):
    """A URDF object's mass comes from its meshes' volume: out of range, the set's check names it before any
    episode (the first object being fine), and gws-run stops with one line and nothing created."""
    from gws.app.run import main as run_main
    from gws.sim_backend.spawn import check_object_set

    path = tmp_path / "heavy.yaml"
    path.write_text(_set_text(_obj(name="light", primitive=GOOD["primitive"], material="wood", mass="0.2"),
                              _obj(name="metal-duck", urdf="pybullet_data:duck_vhacd.urdf", material="metal",
                                   scale="1.6")))
    objects = load_object_set(path)  # the file itself is fine
    with pytest.raises(ObjectSetError) as info:
        check_object_set(objects)
    assert "metal-duck" in str(info.value) and "mass" in str(info.value)
    runs = tmp_path / "runs"
    assert run_main(["--sim", "--plain", "--objects", str(path), "--record-dir", str(runs)]) == 2
    assert not runs.exists()


def test_twinned_names_the_test_objects_the_tables_leave_out() -> None:
    from gws.sim_backend.object_identity import twinned

    assert twinned(load_object_set("test")) == {"soft-ball", "glass-jar", "glass-bauble"}
    assert twinned(load_object_set("validation")) == set()


def test_a_set_read_again_is_parsed_once_and_again_when_the_file_changes(tmp_path):
    """The evaluation reads its object set for every episode's fresh robot: an unchanged file gives the same
    parsed set, a changed one (its size or time) its new content, a broken one its error every time."""
    import os

    path = tmp_path / "own.yaml"
    body = "objects:\n  - {{name: {name}, primitive: {{shape: box, size: [0.05, 0.05, 0.05]}}, material: wood}}\n"
    path.write_text(body.format(name="cube"))
    first = load_object_set(path)
    assert load_object_set(path) is first
    path.write_text(body.format(name="block"))
    os.utime(path, ns=(1, 1))  # a new modification time even within the file system's time resolution
    assert load_object_set(path).names == ("block",)
    path.write_text("objects: []\n")
    for _ in range(2):
        with pytest.raises(ObjectSetError, match="non-empty list"):
            load_object_set(path)
