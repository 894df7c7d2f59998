# Control ticks of two physics steps: the simulated gripper controller, wrist, fingertip sensors and clock
# at 120 Hz over pybullet's 240 Hz (docs/sim-physics.md#control-ticks). Not the default: it moves every
# simulated outcome a little, so datasets, models and figures made on the defaults do not carry over.
#   python bench/bench_sim.py --config docs/sim/ticks-120hz.yaml
physics:
  substeps: 2
