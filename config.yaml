# gws default configuration. `--config FILE` lays a file of yours over this one: write only what changes.
# Units: metres, radians, seconds, newtons. Frame: the robot/world frame, z up.

physics:
  # Fixed for the whole project: grasp outcomes (and so every label in a dataset) move with these.
  # 120 Hz or 20 iterations is close to chaotic; above 240/50 is 30-45 % slower for no clear gain.
  timestep_hz: 240
  solver_iterations: 50
  gravity: -9.81

workspace:
  center: [0.70, 0.0]       # box centre, x y
  size: [0.40, 0.30]        # inner extent of the packaging box, x y
  wall_height: 0.06
  wall_thickness: 0.01
  table_height: 0.72        # z of the table top = the box floor

safety:
  max_grip_force: 200       # of 255; the 3F's full force is ~60-100 N per finger, keep a margin for glass
  max_fingertip_force: 60.0 # N per pad; arm motion stops above this (OptoForce OMD-20 nominal range is 40 N in z, overload at 2x)
  min_palm_height: 0.005    # m above the table top: 5 mm so the palm never scrapes the table
  max_palm_height: 0.45
  max_speed: 0.5            # m/s Cartesian; grasp approach runs at a third of this
  max_yaw_rate: 3.0         # rad/s

grasp:
  approach_s: 0.3
  approach_height: 0.05
  close_s: 1.5
  lift_height: 0.15
  lift_s: 1.0
  hold_s: 0.5
  close_speed: 255
  close_force: 150
  success_height: 0.08

sim:
  gui: false
  seed: 0
  objects: test.yaml        # a shipped set (train.yaml, test.yaml, set_a.yaml, set_b.yaml) or a path

arm:
  type: sim_wrist           # sim_wrist: a kinematic wrist; the Fetch arm comes with its own types
  speed: 0.25
  transit_height: 0.12
  max_force: 400.0

gripper:
  type: sim
  activation_s: 0.2
  mode_change_s: 0.3

sensors:
  type: sim
  rate_hz: 100.0
  noise_std: 0.2
  bias_std: 0.05
  quantization: 0.01
  lowpass_hz: 30.0

camera:
  type: sim
  width: 160
  height: 120
  fov_deg: 55.0
  eye: [0.15, 0.0, 1.45]
  target: [0.70, 0.0, 0.72]
  near: 0.05
  far: 3.0
