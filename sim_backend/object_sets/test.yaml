# The 20 test objects never seen in training: Set A (harder) + Set B (easier), tagged with set
# Written for gws; see sim_backend/object_set.py for the schema.
name: test
description: "The 20 test objects never seen in training: Set A (harder) + Set B (easier), tagged with set"
objects:
  - name: teddy
    urdf: pybullet_data:teddy_vhacd.urdf
    scale: 1.0
    material: stuffed_fabric
    mass: 0.08
    set: A
    note: "teddy bear 8x10x6.5 cm: soft, irregular, articulated-looking"
  - name: mug
    urdf: pybullet_data:objects/mug.urdf
    scale: 0.8
    material: ceramic
    mass: 0.35
    set: A
    note: "mug with handle 7x10x8 cm: concave"
  - name: glass-bauble
    urdf: pybullet_data:sphere_small.urdf
    scale: 1.0
    material: glass
    mass: 0.06
    set: A
    note: "light hollow glass sphere r3 cm: slippery, rolls"
  - name: metal-bar
    primitive: {shape: box, size: [0.12, 0.025, 0.03]}
    material: metal
    set: A
    note: "elongated heavy bar 12x2.5x3 cm (0.24 kg): low, slips out along its axis"
  - name: slim-bottle
    primitive: {shape: cylinder, radius: 0.018, height: 0.14}
    material: hard_plastic
    mass: 0.07
    set: A
    note: "tall slim light bottle r1.8 x 14 cm: topples when a finger pushes it"
  - name: ceramic-slab
    primitive: {shape: box, size: [0.10, 0.07, 0.03]}
    material: ceramic
    mass: 0.45
    set: A
    note: "flat heavy slab 10x7x3 cm: little to pinch, heavy for its height"
  - name: random-000
    urdf: pybullet_data:random_urdfs/000/000.urdf
    scale: 0.8
    material: elastic_plastic
    set: A
    note: "flat irregular plate 8x10x3 cm"
  - name: random-052
    urdf: pybullet_data:random_urdfs/052/052.urdf
    scale: 0.8
    material: metal
    set: A
    note: "flat wide plate, rocks a little 10x10x3 cm"
  - name: random-597
    urdf: pybullet_data:random_urdfs/597/597.urdf
    scale: 1.0
    material: wood
    set: A
    note: "elongated bar 4x13x3 cm"
  - name: random-759
    urdf: pybullet_data:random_urdfs/759/759.urdf
    scale: 1.1
    material: glass
    set: A
    note: "elongated bar: slippery 4x11x4 cm"
  - name: duck
    urdf: pybullet_data:duck_vhacd.urdf
    scale: 1.0
    material: elastic_plastic
    set: B
    note: "rubber duck 9x8.5x6 cm"
  - name: wood-box
    primitive: {shape: box, size: [0.05, 0.06, 0.08]}
    material: wood
    set: B
    note: "block 5x6x8 cm"
  - name: metal-can
    primitive: {shape: cylinder, radius: 0.033, height: 0.1}
    material: metal
    mass: 0.25
    set: B
    note: "can r3.3 x 10 cm"
  - name: plastic-case
    primitive: {shape: box, size: [0.06, 0.04, 0.09]}
    material: hard_plastic
    mass: 0.15
    set: B
    note: "case 6x4x9 cm"
  - name: pillow
    primitive: {shape: box, size: [0.08, 0.08, 0.05]}
    material: stuffed_fabric
    set: B
    note: "small pillow 8x8x5 cm"
  - name: ceramic-cup
    primitive: {shape: cylinder, radius: 0.035, height: 0.08}
    material: ceramic
    mass: 0.3
    set: B
    note: "cup r3.5 x 8 cm (as a cylinder)"
  - name: glass-jar
    primitive: {shape: cylinder, radius: 0.03, height: 0.09}
    material: glass
    mass: 0.3
    set: B
    note: "jar r3 x 9 cm"
  - name: random-740
    urdf: pybullet_data:random_urdfs/740/740.urdf
    scale: 0.8
    material: hard_plastic
    set: B
    note: "compact lump 8x8x8 cm"
  - name: random-792
    urdf: pybullet_data:random_urdfs/792/792.urdf
    scale: 0.8
    material: wood
    set: B
    note: "compact lump 8x8x8 cm"
  - name: soft-ball
    primitive: {shape: sphere, radius: 0.035}
    material: elastic_plastic
    set: B
    note: "soft ball r3.5 cm"
