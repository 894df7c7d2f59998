# The 20 validation objects, where choices are made (docs/protocol.md): a harder half (set: A, like Test
# Set A: irregular meshes, a jointed object, thin, flat, elongated, slippery) and an easier half (set: B,
# like Test Set B: compact blocks, cans, balls, lumps), each half over all seven materials.
# Disjoint from train.yaml and test.yaml (no shared mesh file, no primitive of the same shape, size and
# material) with no near-twin in training (sim_backend/object_identity.py; tests/test_objects.py checks
# both); nothing from random_urdfs 900-999.
# Written for gws; see sim_backend/object_set.py for the schema.
name: validation
description: "The 20 validation objects (choices are made here, never on test): Set A-like (harder) + Set B-like (easier), tagged with set"
objects:
  - name: bunny
    urdf: assets/bunny.urdf
    scale: 1.0
    material: ceramic
    set: A
    note: "ceramic bunny figurine 4.6x7.2x9.9 cm: irregular (Stanford bunny mesh, convex-hull collision)"
  - name: rubber-ring
    urdf: assets/torus.urdf
    scale: 1.0
    material: elastic_plastic
    rpy: [1.5708, 0.0, 0.0]
    set: A
    note: "ring 9 cm across, 3 cm thick, lying flat: low and round"
  - name: folding-ruler
    urdf: assets/folding_ruler.urdf
    scale: 1.0
    material: wood
    set: A
    note: "two 6.5 cm legs hinged at the middle (13x2.5x2.5 cm): jointed, folds when pushed"
  - name: random-309
    urdf: pybullet_data:random_urdfs/309/309.urdf
    scale: 1.0
    material: glass
    set: A
    note: "upright thin slab 3.7x12.6x9.3 cm: tall, narrow, slippery"
  - name: ceramic-vase
    primitive: {shape: cylinder, radius: 0.022, height: 0.13}
    material: ceramic
    mass: 0.25
    set: A
    note: "slim vase r2.2 x 13 cm standing: tall, topples"
  - name: plastic-lid
    primitive: {shape: box, size: [0.11, 0.06, 0.025]}
    material: hard_plastic
    mass: 0.08
    set: A
    note: "flat hollow lid 11x6x2.5 cm: low, light, little to pinch"
  - name: random-415
    urdf: pybullet_data:random_urdfs/415/415.urdf
    scale: 0.8
    material: metal
    set: A
    note: "flat irregular plate 8x10x2.8 cm"
  - name: random-166
    urdf: pybullet_data:random_urdfs/166/166.urdf
    scale: 1.0
    material: hard_plastic
    set: A
    note: "elongated bar 4x13x3.3 cm"
  - name: random-502
    urdf: pybullet_data:random_urdfs/502/502.urdf
    scale: 0.8
    material: wood
    set: A
    note: "thin upright slab 3.3x8x7.5 cm: narrow, tips"
  - name: random-808
    urdf: pybullet_data:random_urdfs/808/808.urdf
    scale: 0.8
    material: stuffed_fabric
    mass: 0.05
    set: A
    note: "flat soft pad 8x8x2.8 cm"
  - name: random-629
    urdf: pybullet_data:random_urdfs/629/629.urdf
    scale: 0.8
    material: elastic_plastic
    set: B
    note: "compact lump 8x8x7.7 cm"
  - name: glass-paperweight
    primitive: {shape: cylinder, radius: 0.036, height: 0.04}
    material: glass
    set: B
    note: "paperweight r3.6 x 4 cm: heavy, slippery"
  - name: metal-weight
    primitive: {shape: box, size: [0.04, 0.04, 0.035]}
    material: metal
    set: B
    note: "solid weight 4x4x3.5 cm"
  - name: beanbag
    primitive: {shape: box, size: [0.07, 0.06, 0.04]}
    material: stuffed_fabric
    mass: 0.06
    set: B
    note: "beanbag 7x6x4 cm"
  - name: ceramic-caddy
    primitive: {shape: box, size: [0.06, 0.05, 0.07]}
    material: ceramic
    mass: 0.3
    set: B
    note: "hollow caddy 6x5x7 cm"
  - name: metal-tin
    primitive: {shape: cylinder, radius: 0.027, height: 0.065}
    material: metal
    mass: 0.2
    set: B
    note: "tin r2.7 x 6.5 cm"
  - name: glass-block
    primitive: {shape: box, size: [0.045, 0.065, 0.06]}
    material: glass
    mass: 0.35
    set: B
    note: "glass block 4.5x6.5x6 cm"
  - name: wood-ball
    primitive: {shape: sphere, radius: 0.045}
    material: wood
    set: B
    note: "wooden ball r4.5 cm"
  - name: plastic-jar
    primitive: {shape: cylinder, radius: 0.038, height: 0.07}
    material: hard_plastic
    mass: 0.1
    set: B
    note: "hollow jar r3.8 x 7 cm"
  - name: rubber-brick
    primitive: {shape: box, size: [0.07, 0.04, 0.045]}
    material: elastic_plastic
    set: B
    note: "rubber brick 7x4x4.5 cm"
