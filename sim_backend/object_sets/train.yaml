# 52 training objects: pybullet_data meshes, random_urdfs 000-899 and primitives over all seven materials
# Written for gws; see sim_backend/object_set.py for the schema.
name: train
description: "52 training objects: pybullet_data meshes, random_urdfs 000-899 and primitives over all seven materials"
objects:
  - name: lego-brick
    urdf: pybullet_data:lego/lego.urdf
    scale: 2.0
    material: hard_plastic
    note: "toy brick, 6.6x6.6x4.6 cm (box collision)"
  - name: jenga-block
    urdf: pybullet_data:jenga/jenga.urdf
    scale: 0.8
    material: wood
    note: "long flat block 12x4x2.4 cm"
  - name: wood-stick
    urdf: pybullet_data:block.urdf
    scale: 1.0
    material: wood
    mass: 0.05
    note: "square stick 10x1.8x1.8 cm"
  - name: domino
    urdf: pybullet_data:domino/domino.urdf
    scale: 1.5
    material: wood
    mass: 0.05
    note: "domino standing on its end, 1x3.8x7.6 cm: tips over"
  - name: metal-cube
    urdf: pybullet_data:cube_small.urdf
    scale: 1.0
    material: metal
    note: "solid aluminium cube 5 cm"
  - name: metal-cylinder
    primitive: {shape: cylinder, radius: 0.02, height: 0.08}
    material: metal
    note: "solid bar r2 x 8 cm"
  - name: metal-block
    primitive: {shape: box, size: [0.04, 0.04, 0.06]}
    material: metal
    note: "solid block 4x4x6 cm"
  - name: metal-ball
    primitive: {shape: sphere, radius: 0.025}
    material: metal
    note: "solid ball r2.5 cm"
  - name: plastic-box
    primitive: {shape: box, size: [0.05, 0.07, 0.05]}
    material: hard_plastic
    mass: 0.12
    note: "hollow case 5x7x5 cm"
  - name: plastic-bottle
    primitive: {shape: cylinder, radius: 0.025, height: 0.11}
    material: hard_plastic
    mass: 0.15
    note: "capped bottle r2.5 x 11 cm"
  - name: plastic-ball
    primitive: {shape: sphere, radius: 0.04}
    material: hard_plastic
    mass: 0.08
    note: "hollow ball r4 cm"
  - name: rubber-block
    primitive: {shape: box, size: [0.06, 0.06, 0.04]}
    material: elastic_plastic
    note: "soft block 6x6x4 cm"
  - name: rubber-puck
    primitive: {shape: cylinder, radius: 0.03, height: 0.06}
    material: elastic_plastic
    note: "squeeze toy r3 x 6 cm"
  - name: rubber-ball
    primitive: {shape: sphere, radius: 0.03}
    material: elastic_plastic
    note: "bouncy ball r3 cm"
  - name: cushion
    primitive: {shape: box, size: [0.1, 0.07, 0.06]}
    material: stuffed_fabric
    note: "small cushion 10x7x6 cm"
  - name: plush-roll
    primitive: {shape: cylinder, radius: 0.04, height: 0.08}
    material: stuffed_fabric
    note: "plush roll r4 x 8 cm"
  - name: plush-ball
    primitive: {shape: sphere, radius: 0.05}
    material: stuffed_fabric
    note: "plush ball r5 cm"
  - name: wood-post
    primitive: {shape: box, size: [0.03, 0.03, 0.1]}
    material: wood
    note: "tall post 3x3x10 cm standing"
  - name: wood-dowel
    primitive: {shape: cylinder, radius: 0.02, height: 0.12}
    material: wood
    rpy: [1.5708, 0.0, 0.0]
    note: "dowel r2 x 12 cm lying"
  - name: wood-plank
    primitive: {shape: box, size: [0.08, 0.05, 0.03]}
    material: wood
    note: "plank 8x5x3 cm"
  - name: glass-vial
    primitive: {shape: cylinder, radius: 0.025, height: 0.09}
    material: glass
    mass: 0.2
    note: "thick-walled vial r2.5 x 9 cm"
  - name: glass-cube
    primitive: {shape: box, size: [0.05, 0.05, 0.05]}
    material: glass
    note: "solid glass cube 5 cm"
  - name: glass-marble
    primitive: {shape: sphere, radius: 0.02}
    material: glass
    note: "large marble r2 cm"
  - name: ceramic-bowl
    primitive: {shape: cylinder, radius: 0.04, height: 0.06}
    material: ceramic
    mass: 0.3
    note: "small bowl r4 x 6 cm (as a cylinder)"
  - name: ceramic-block
    primitive: {shape: box, size: [0.06, 0.03, 0.06]}
    material: ceramic
    note: "tile stack 6x3x6 cm"
  - name: ceramic-ball
    primitive: {shape: sphere, radius: 0.03}
    material: ceramic
    note: "ceramic ball r3 cm"
  - name: random-004
    urdf: pybullet_data:random_urdfs/004/004.urdf
    scale: 0.8
    material: metal
    note: "irregular lump, rests on its own feet, 8x8x10 cm"
  - name: random-041
    urdf: pybullet_data:random_urdfs/041/041.urdf
    scale: 0.8
    material: hard_plastic
    note: "irregular lump, rests on its own feet, 8x8x8 cm"
  - name: random-053
    urdf: pybullet_data:random_urdfs/053/053.urdf
    scale: 0.8
    material: elastic_plastic
    note: "irregular lump, rests on its own feet, 8x8x8 cm"
  - name: random-067
    urdf: pybullet_data:random_urdfs/067/067.urdf
    scale: 0.8
    material: stuffed_fabric
    mass: 0.06
    note: "irregular lump, rests on its own feet, 8x8x8 cm"
  - name: random-095
    urdf: pybullet_data:random_urdfs/095/095.urdf
    scale: 0.8
    material: wood
    note: "irregular lump, rests on its own feet, 8x8x8 cm"
  - name: random-173
    urdf: pybullet_data:random_urdfs/173/173.urdf
    scale: 0.8
    material: glass
    note: "irregular lump, rests on its own feet, 8x10x8 cm"
  - name: random-028
    urdf: pybullet_data:random_urdfs/028/028.urdf
    scale: 0.8
    material: ceramic
    note: "irregular lump, rests on its own feet, 10x8x8 cm"
  - name: random-197
    urdf: pybullet_data:random_urdfs/197/197.urdf
    scale: 0.8
    material: metal
    note: "irregular lump, rests on its own feet, 8x10x8 cm"
  - name: random-198
    urdf: pybullet_data:random_urdfs/198/198.urdf
    scale: 0.8
    material: hard_plastic
    note: "irregular lump, rests on its own feet, 8x8x8 cm"
  - name: random-236
    urdf: pybullet_data:random_urdfs/236/236.urdf
    scale: 0.8
    material: elastic_plastic
    note: "irregular lump, rests on its own feet, 8x10x10 cm"
  - name: random-246
    urdf: pybullet_data:random_urdfs/246/246.urdf
    scale: 0.8
    material: stuffed_fabric
    mass: 0.06
    note: "irregular lump, rests on its own feet, 8x8x8 cm"
  - name: random-255
    urdf: pybullet_data:random_urdfs/255/255.urdf
    scale: 0.8
    material: wood
    note: "irregular lump, rests on its own feet, 8x8x8 cm"
  - name: random-300
    urdf: pybullet_data:random_urdfs/300/300.urdf
    scale: 0.8
    material: glass
    note: "irregular lump, rests on its own feet, 8x8x8 cm"
  - name: random-323
    urdf: pybullet_data:random_urdfs/323/323.urdf
    scale: 0.8
    material: ceramic
    note: "irregular lump, rests on its own feet, 8x10x8 cm"
  - name: random-343
    urdf: pybullet_data:random_urdfs/343/343.urdf
    scale: 0.8
    material: metal
    note: "irregular lump, rests on its own feet, 8x8x8 cm"
  - name: random-345
    urdf: pybullet_data:random_urdfs/345/345.urdf
    scale: 0.8
    material: stuffed_fabric
    mass: 0.07
    note: "irregular lump, rests on its own feet, 8x8x8 cm"
  - name: random-007
    urdf: pybullet_data:random_urdfs/007/007.urdf
    scale: 0.8
    material: ceramic
    note: "flat plate 8x10x3 cm"
  - name: random-011
    urdf: pybullet_data:random_urdfs/011/011.urdf
    scale: 0.75
    material: hard_plastic
    note: "flat plate 7x12x3 cm"
  - name: random-024
    urdf: pybullet_data:random_urdfs/024/024.urdf
    scale: 0.8
    material: elastic_plastic
    note: "flat plate 8x10x3 cm"
  - name: random-039
    urdf: pybullet_data:random_urdfs/039/039.urdf
    scale: 0.8
    material: glass
    note: "flat plate 10x8x3 cm"
  - name: random-069
    urdf: pybullet_data:random_urdfs/069/069.urdf
    scale: 0.8
    material: stuffed_fabric
    mass: 0.05
    note: "flat pad 8x10x3 cm"
  - name: random-009
    urdf: pybullet_data:random_urdfs/009/009.urdf
    scale: 1.0
    material: ceramic
    note: "bar 4x10x3 cm"
  - name: random-023
    urdf: pybullet_data:random_urdfs/023/023.urdf
    scale: 1.0
    material: glass
    note: "bar 4x10x3 cm"
  - name: random-033
    urdf: pybullet_data:random_urdfs/033/033.urdf
    scale: 1.0
    material: metal
    note: "bar 4x10x3 cm"
  - name: random-485
    urdf: pybullet_data:random_urdfs/485/485.urdf
    scale: 1.0
    material: elastic_plastic
    note: "bar 4x10x3 cm"
  - name: random-604
    urdf: pybullet_data:random_urdfs/604/604.urdf
    scale: 1.0
    material: hard_plastic
    note: "bar 4x13x3 cm"
