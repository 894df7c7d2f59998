# Test Set B: 10 easier objects (compact blocks, cans, blobs)
# Written for gws; see sim_backend/object_set.py for the schema.
name: set-b
description: "Test Set B: 10 easier objects (compact blocks, cans, blobs)"
objects:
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
