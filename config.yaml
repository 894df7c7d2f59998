# gws default configuration. `--config FILE` lays a file of yours over this one: write only what changes.
# Units: metres, radians, seconds, newtons. Frame: the robot/world frame, z up.

physics:
  # Fixed for the whole project: grasp outcomes (and so every label in a dataset) move with these.
  # 120 Hz or 20 iterations is close to chaotic; above 240/50 is 30-45 % slower for no clear gain.
  timestep_hz: 240
  solver_iterations: 50
  gravity: -9.81
  # Physics steps per control tick: the gripper controller, the wrist, the fingertip sensors and the
  # simulated clock run at timestep_hz / substeps, pybullet still at timestep_hz. 1 (the devices at every
  # physics step) is what every shipped dataset, model and figure was made with. 2 (120 Hz ticks,
  # docs/sim/ticks-120hz.yaml) cuts the simulator's overhead above physics from 17.7 to 16.3 % but moves
  # every outcome a little and lets the scan's probe push objects further (docs/sim-physics.md#control-ticks).
  # It must divide timestep_hz; keep the tick rate at or above sensors.rate_hz.
  substeps: 1

workspace:
  center: [0.70, 0.0]       # box centre, x y
  size: [0.40, 0.30]        # inner extent of the packaging box, x y
  wall_height: 0.06
  wall_thickness: 0.01
  table_height: 0.72        # z of the table top = the box floor
  max_object_height: 0.15   # m: the tallest object the box is specified for (the shipped sets' tallest is 14 cm); the arms
                            # cross above it, and a taller object is refused when placed (object sets allow 20 cm)

safety:
  max_grip_force: 200       # of 255; the 3F's full force is ~60-100 N per finger, keep a margin for glass
  max_fingertip_force: 60.0 # N per pad; arm motion stops above this (OptoForce OMD-20 nominal range is 40 N in z, overload at 2x)
  min_palm_height: 0.005    # m above the table top: 5 mm so the palm never scrapes the table
  max_palm_height: 0.45
  max_speed: 0.5            # m/s Cartesian; grasp approach runs at a third of this
  max_yaw_rate: 3.0         # rad/s
  on_fault: open            # the gripper in a safe stop: open, or hold (keep an object aloft while the arm stops)

grasp:
  approach_s: 0.3
  approach_height: 0.05
  close_s: 2.5               # s: at 110 mm/s every finger has stopped by 2.48 s (docs/simulator.md#the-grasp-interaction)
  lift_height: 0.15
  lift_s: 1.0
  hold_s: 0.5
  close_speed: 255          # the 3F's speed register: fingertips at 22 (0) to 110 mm/s (255)
  close_force: 150
  success_height: 0.08

sim:
  gui: false
  seed: 0
  objects: validation.yaml  # gws-run --sim, gws-sim: a shipped set (train, validation, test, set_a, set_b) or a path;
                            # the validation objects, since the test objects are run for the tables only (docs/protocol.md)

localization:              # touch-localization particle filter (docs/method.md#touch-localization)
  n_particles: 5000
  motion_sigma: 0.005       # m per scan: touching may push the object a little
  touched_sigma: 0.005      # m, the motion model's std after a scan that touched the object
  push_distance: 0.0        # m: after a touch, particles also move U(0, this) along that scan (0 = the paper)
  # The paper's model is free 2.5 cm x0.1, contact 2.5 cm x3, no offset: it localizes to ~6 cm after 8
  # scans on synthetic objects. One object in the box makes a contact strong evidence (x30), and a particle
  # is the object's centre while the probe stops on its surface (offset 3 cm): docs/localization.md#the-occupancy-model.
  free_radius: 0.025        # m around the swept, contact-free path
  contact_radius: 0.03      # m around the (offset) contact point
  free_weight: 0.1
  contact_weight: 30.0
  contact_offset: 0.03      # m past the contact along the scan
  # Beyond the paper, model: disk: each particle is an object disk (centre and radius); a contact is its
  # surface, felt by A's shell or the pads of B and C that sweep beside it; a free line rules out the disks
  # any of them would have met. A contact the belief cannot explain (the object slid away unfelt) draws a
  # share of the particles anew from that contact (sensor resetting). docs/localization.md#the-disk-model.
  # model: ellipse (the default, issue 16) makes each particle an ellipse (centre, semi-axes, yaw), so that
  # bars and bricks are found with their extent and yaw; disk is its round special case.
  # docs/localization.md#the-ellipse-model.
  model: ellipse            # ellipse, disk, or occupancy (the paper's bands, with the knobs above)
  radius_min: 0.01          # m, the disks' radii: uniform over this range at first
  radius_max: 0.07
  radius_sigma: 0.002       # m of radius jitter per scan
  contact_sigma: 0.006      # m: std of where a touch comes against where the disk predicts it
  miss_weight: 0.1          # factor of a disk some sensor should have touched and did not
  stray_weight: 0.0333      # floor factor of a disk that does not explain a touch
  push_weight: 0.1          # odds that a shape met before the stop was pushed there unfelt (it moves with the scan; 0 = never)
  aspect_min: 0.2           # ellipse model: the smallest minor / major semi-axis (uniform over aspect_min .. 1 at first)
  aspect_sigma: 0.03        # ellipse model: aspect jitter per scan
  yaw_sigma: 0.05           # ellipse model: rad of yaw jitter per scan

scan:
  pattern: fixed            # fixed (the paper's parallel sweeps) or info_gain (next line by expected information)
  n_scans: 8
  speed: 0.07               # m/s along the line: a light object slides ahead on less than the threshold, so slower pushes it less
  force_threshold: 1.0      # N on the probe fingertip = contact (5x the 0.2 N sensor noise)
  probe_height: 0.02        # m above the box floor
  margin: 0.005             # m from the walls to the lines, besides the hand's half width (5.5 cm) at the sides
  fixed_axis: x             # lines along the 0.4 m side, 3.4 cm apart
  object_radius: 0.03       # info_gain's prior object radius
  hover_height: 0.15        # m, probe tip above the floor where each line's descent starts (tallest object 14 cm)
  descent_speed: 0.05       # m/s: the fingertips' undersides have no sensor, so the descent is slow and guarded
  rise_speed: 0.2           # m/s back up to the hover height
  backoff: 0.01             # m back along the line after a touch, so the rise does not drag the object up
  stop_force: 5.0           # N: the force limit the scan's guarded moves ask the arm for; every arm floors it at its
                            # effort estimate's noise floor (15 N: the Fetch's min_force_limit, the simulated arms too)
  light_threshold: 0.35     # N: also a touch, the mean force over light_window samples: a 50-80 g object slides on 0.2-0.5 N
  light_window: 15          # samples (0.15 s at 100 Hz): 0.05 N of noise left in that mean
  rest_s: 0.2               # s resting at the hover after the tare: with the descent's samples, the rest reading
  push_drift: 0.1           # N: the push detector, a CUSUM per finger on the force along its push axis
  push_alarm: 2.0           # N: that sum's touch level with no noise (0 = off); raised to fit the noise at rest
  push_false_touch_s: 1800  # s of sweeping per false touch per finger the alarm is set for (3x the 10 min target)
  target_spread: 0.03       # m: after the n_scans lines, scan on (most informative line) while the belief is wider
  max_scans: 14             # lines of one localization at most, those extra ones included
  # the planner's finer knobs (rarely changed)
  probe_finger: A           # the finger whose fingertip is the probe point
  probe_radius: 0.008       # m, fingertip radius of the info_gain predictive model
  alternate: true           # fixed pattern: every other line reversed, so contacts come from both sides
  candidate_angles_deg: [0.0, 45.0, 90.0, 135.0]  # info_gain: directions of the candidate lines (both senses)
  candidate_offsets: 21     # info_gain: parallel lines per direction
  bin_size: 0.02            # info_gain: m, resolution of the predicted first contact
  max_eval_particles: 2000  # info_gain: the belief is subsampled to at most this
  length_cost: 0.0          # info_gain: nats per metre of line (0 = information only)
  min_line_length: 0.05     # m: shorter candidate lines are dropped
  allow_repeats: false      # info_gain: may a localization scan the same line twice

policy:                     # the decision makers, each a type: the learned ones by default (docs/method.md#the-closed-loop)
  initial:                  # the initial grasp around the location estimate (vision: from the depth image, no scan)
    type: random
    align_aspect: 1.5       # estimated footprint a / b from which the palm follows its major axis (0 = never;
                            # chosen on the validation objects: docs/localization.md#the-footprint-for-the-grasp)
    align_sigma: 0.3        # rad of noise on that yaw
    dz_low: -0.025          # m: the palm height offset about the nominal, uniform in [dz_low, dz_high] (cut at the
    dz_high: 0.085          # grasp floor; chosen on the validation objects: docs/protocol.md)
    # Beyond the paper, type: touch measures the object's top first (a guarded descent of the probe finger over
    # the estimate) and grasps grip_depth below it, with the options above for x, y, yaw and the fallback height
    # (docs/method.md#height-by-touch): initial: {type: touch, grip_depth: 0.08, descent_speed: 0.05}
  encoder: {type: autoencoder, checkpoint: default}  # Encode: H = M_ENC(pre-lift window); default = the shipped weights
  stability: {type: learned, checkpoint: default}    # Stability?: M_stability(H) before the lift (models/weights/MODEL_CARD.md)
  regrasp: {type: learned, checkpoint: default, step_xy: 0.025, step_z: 0.1, step_yaw_deg: 90.0}
                            # Adjust: pi_regrasp(H), the arg-max bin per dimension, its centre applied over +-2.5 cm in
                            # x, y (step_xy), +-10 cm in z (step_z) and +-90 deg (step_yaw_deg); the paper's: 2.5 cm each
                            # and 45 deg (step_z: 0.025, step_yaw_deg: 45); the z and yaw ranges were chosen on the
                            # validation objects (docs/protocol.md#the-re-grasp-step-range)
  # The paper's baselines, one line each: encoder: none, stability: lift_test (lift, then judge by what the
  # fingers feel: docs/lift_check.md), regrasp: random (uniform within the re-grasp ranges, docs/method.md#re-grasping).
  p_threshold: null         # Stability? succeeds above this; null: the estimator's own (0.55 for the shipped weights,
                            # 0.5 for the lift test), chosen on the validation objects against 0.3 and 0.7 (docs/protocol.md)
  max_trials: 4             # T_max, the initial grasp included

features:                   # the conditional LSTM auto-encoder (gws-train features; docs/method.md#haptic-features)
  window:                   # the stretch of each grasp it sees: approach to lift, what the robot has before lifting
    start: approach
    end: lift               # null: start + length_s (e.g. 4.0 s with the lift: outcome detection, not prediction)
    length_s: 2.8           # s, the padded length: approach 0.3 + close 2.5 s, 280 samples at 100 Hz
    downsample: 2           # block mean of 2: 140 steps at 50 Hz (not downsampled they cost about 2.6x per epoch)
  hidden: 64                # LSTM units of M_ENC and M_DEC
  latent: 32                # size of H
  layers: 1
  epochs: 50                # 7-8 min on the default dataset, loading included (docs/benchmarks.md)
  batch: 64
  lr: 0.002                 # Adam (the paper's 1e-5 suits its data scale)
  grad_clip: 1.0
  seed: 0
  held_out: 0.1             # of the episodes, for the held-out reconstruction error (the paper: 10 %)
  threads: 1                # torch CPU threads, fixed so that training is deterministic; 2 is 15x slower
                            # whenever anything else runs on a 2-core machine (docs/benchmarks.md)

decisions:                  # M_stability and pi_regrasp on H (gws-train stability / regrasp; docs/method.md#re-grasping)
  # Tuned on 3 folds of the training episodes of the default dataset (the held-out 10 % untouched, the test
  # objects never seen; models/weights/MODEL_CARD.md): both overfit within 10 epochs without dropout and
  # weight decay, with them the validation loss is flat from epoch 20 to 40.
  stability:                # every labelled interaction (lifted), label = its success
    hidden: [512, 512, 256, 128, 64]  # the paper's layers (ReLU), then one sigmoid output
    dropout: 0.3            # after every hidden layer, while training
    epochs: 30              # about 15 s on one thread
    batch: 128
    lr: 0.001               # Adam (the paper's 5e-5 suits its data scale)
    weight_decay: 0.001
    seed: 0                 # initial weights, batch order, held-out episodes (0 and 0.1: the features' own split)
    held_out: 0.1           # of the episodes: for the held-out metrics and the choice of p_threshold
    threads: 1
  regrasp:                  # every re-grasp: H of the grasp before, the applied adjustment's bins, its success
    hidden: [128, 64]       # then 4 x 5 sigmoid outputs (dx, dy, dz, dtheta; 5 bins each)
    dropout: 0.5
    epochs: 30              # a few seconds
    batch: 64
    lr: 0.001               # Adam (the paper's 5e-7 suits its data scale)
    weight_decay: 0.001
    seed: 0
    held_out: 0.1
    threads: 1

run:
  tick_hz: 100.0
  scan_timeout_s: 300.0     # wall-clock limits per stage; a stage past its limit triggers the safe stop
  grasp_timeout_s: 120.0
  episode_timeout_s: 1200.0
  verify_s: 0.5
  record_dir: runs

collect:                    # gws-collect: the paper's protocol (docs/method.md#the-dataset), about 7,800 interactions
  set1:                     # all 52 training objects, 50-55 initial grasps each, one random re-grasp each
    objects: train.yaml
    only: []
    grasps: [50, 55]
    regrasps: [1, 1]
  set2:                     # 7 objects over the 7 materials, 80-100 initial grasps each, 2-3 re-grasps each
    objects: train.yaml
    only: [metal-cylinder, plastic-bottle, rubber-block, plush-roll, jenga-block, glass-vial, ceramic-bowl]
    grasps: [80, 100]
    regrasps: [2, 3]
  vision_xy_sigma: 0.01     # initial grasps from the depth image (centroid, principal axis, height) + noise
  vision_theta_sigma: 0.3
  vision_z_sigma: 0.015
  vision_explore: 0.25      # probability of a random gripper mode instead of the footprint's choice
  initial: vision           # initial grasps from the depth image (the paper's protocol), or random: around the
                            # object's true position (the closed loop's regime, oracle location)
  lift_all: true            # lift every grasp (the paper's protocol); false: an episode's grasps before its last
                            # are let go before the lift, as the tree's loop does (no label)
  regrasp: random           # re-grasp adjustments: random, uniform within the ranges (the paper's protocol), or
                            # learned: pi_regrasp(H of the grasp before) of regrasp_checkpoint (its own loop's data)
  regrasp_checkpoint: default  # with learned: the gws-train regrasp folder (default: the shipped one)
  regrasp_explore: 0.2      # with learned: probability of a uniform random adjustment instead of the policy's
  frame_scale: 2            # stored frames: camera resolution / 2 (80x60 on the defaults)
  depth: true
  shard_episodes: 10        # one HDF5 shard per 10 episodes: the unit of resume and of determinism
  workers: 0                # 0: one worker process per core
  put_away: place           # on the devices (docs/devices.md#collecting-on-your-robot): after an episode's last grasp
                            # a held object is carried to a random pose in the box and put down; drop: let fall there

arm:
  type: sim_wrist           # sim_wrist: a kinematic wrist; the Fetch arm comes with its own types
  speed: 0.25
  transit_height: 0.12
  max_force: 400.0          # N the wrist constraint may exert
  # the arm's own contact sense, as the real Fetch's (sim_backend/effort.py): guarded moves stop on a force
  # estimated from noisy samples, never below min_force_limit
  effort_noise_std: 2.0     # N per axis, white noise of the estimate
  effort_rate_hz: 100.0     # samples of the estimate per second
  effort_latency_s: 0.04    # s from a sample to the stop it triggers (joint states, guard, cancel)
  min_force_limit: 15.0     # N, floor of guarded-move limits (the Fetch's; the effort noise)

gripper:
  type: sim
  activation_s: 0.2
  mode_change_s: 0.3
  pad_stiffness: 25000.0    # N/m of a fingertip pad's contact: the sensor's dome (the OptoForce's, 1.6 mm at 40 N)
  pad_damping: 10.0         # N s/m of a fingertip pad's contact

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
