# gws-run --config config.robot.yaml: the real robot (a file laid over config.yaml, like any --config file):
# the Fetch arm through rosbridge, the Robotiq 3F over Modbus TCP, the OptoForce DAQs over USB serial, no
# camera (the method is tactile only). `gws-check --config config.robot.yaml` checks all three first;
# `gws-run --config config.robot.yaml --dry` plans and shows every arm motion without moving the arm.
# Set-up, wiring, ports, the udev rule: README.md#hardware-set-up; the robot side: docs/fetch.md#on-the-robot.

camera:
  type: none
# An Intel RealSense for policy.initial: vision (pip install 'gws[realsense]'; docs/devices.md#the-camera):
#   type: realsense
#   serial: ""                  # "" = the first RealSense found; rs-enumerate-devices lists the serials
#   width: 640                  # of the depth and colour streams; height 480, fps 30
#   align_depth: true           # depth aligned to the colour camera: the pose below is the colour camera's
#   xyz: [0.15, 0.0, 1.45]      # the optical frame (x right, y down, z forward) in the base frame, m ...
#   rpy: [-2.4959, 0.0, -1.5708]  # ... roll, pitch, yaw about the fixed x, y, z axes (rad): here looking
#                               # from the Fetch head at the box centre; or camera_to_base: a 4x4, rows
#   timeout_s: 5.0              # a frame with depth must come within this
# Or the paper's PrimeSense (Carmine 1.09, Xtion, Kinect 1) through OpenNI2 (pip install 'gws[openni2]' and
# apt install libopenni2-0 libopenni2-dev): type: openni2, uri: "" (the first device, or an .oni recording),
# registration: true (the pose is then the colour camera's), the same xyz/rpy and timeout_s

gripper:
  type: robotiq_tcp           # robotiq_rtu: the same keys, with port/baudrate/slave instead of host/port/unit
  host: 192.168.1.11          # the 3F's factory IP; the robot PC needs an address in 192.168.1.0/24
  port: 502
  unit: 2                     # the 3F answers on unit 2
  timeout_s: 0.2              # per request: a dead link is an error after (retries + 1) x 0.2 s
  retries: 1
  activation_timeout_s: 20.0  # a full activation (fingers open, scissor homed) takes a few seconds
  mode_change_timeout_s: 10.0
  motion_timeout_s: 10.0
  ack_timeout_s: 1.0          # a command must show in the status (gPRA echo, gGTO, gMOD) within this
  poll_s: 0.01                # the 3F updates its registers at 100 Hz over TCP
  fault_retries: 3            # minor faults (0x09-0x0B): re-send the command this often ...
  fault_timeout_s: 3.0        # ... spread over this; priority faults (0x05-0x07) are waited out as long

sensors:
  type: optoforce
  ports: [/dev/optoforce_a, /dev/optoforce_b, /dev/optoforce_c]  # one single-channel DAQ per finger A, B, C
  # ports: [/dev/optoforce]   # or one 4-channel DAQ, with
  # channels: [1, 2, 3]       # the DAQ channels of fingers A, B, C
  sensitivity:                # counts per newton, per finger and axis Fx, Fy, Fz: from EACH sensor's
    - [71.07, 69.00, 6.11]    # sensitivity report. These are the published OMD-45-FE-1000N values
    - [71.07, 69.00, 6.11]    # (docs/hardware.md#counts-to-newtons), a placeholder until yours are entered; a negative value
    - [71.07, 69.00, 6.11]    # flips that axis into the HAL's frame (z out of the pad, Fz > 0 when pressed)
  speed: 10                   # 100 samples/s (1: 1000, 3: 333, 33: 30, 100: 10)
  filter: 4                   # the DAQ's 15 Hz low-pass (0 none, 1 500 Hz, 2 150, 3 50, 5 5, 6 1.5)
  zero_on_connect: true       # zero the DAQs at connect; tare() works on the host in any case
  read_timeout_s: 0.05
  dead_timeout_s: 0.5         # no frame from a DAQ for 0.5 s = a dead sensor (an error, never a silent zero)
  config_timeout_s: 1.0

workspace:
  max_object_height: 0.15     # m: the tallest object you will put in the box; the arm crosses 2 cm above it (with the
                              # open fingers' 11.7 cm). The default 0.20 puts the transit at 33.7 cm over the table,
                              # out of the Fetch's reach near its base (docs/fetch.md); 0.15 covers the training and
                              # validation objects (the tallest 13 cm)

arm:
  type: fetch_rosbridge       # the Fetch arm through rosbridge_websocket on the robot (docs/fetch.md#on-the-robot)
  host: fetch1                # the robot's host name or address (rosbridge listens on 9090)
  port: 9090
  controller: arm_controller  # or arm_with_torso_controller (the torso is then held in every goal)
  connect_timeout: 5.0        # s to open the websocket and hear /joint_states
  server_timeout: 3.0         # s to hear the action server's status (roslibpy waits 3 s too)
  state_timeout: 0.5          # s: older joint states count as lost (the Fetch publishes at 100 Hz)
  goal_slack: 2.0             # s past a trajectory's planned end before the goal counts as lost and is cancelled
  min_force_limit: 15.0       # N: guarded moves estimate the hand's contact force from joint efforts; below ~15 N that is noise
  dry_run: false              # true: plan and log every trajectory, send nothing (the arm stays still)
  planner: rrtconnect         # or est (the paper's planner; several times slower over the box: bench/bench_planning.py)
  planning_time: 1.0          # s per attempt; 3 attempts, then the motion is an error (the tree's safe stop)
  planning_attempts: 3
  velocity_scaling: 0.3       # of MoveIt's joint velocity limits: a third of full speed near people and a table
  acceleration_scaling: 0.3
  collision_padding: 0.02     # m added to the table and the walls for planning: a margin for where the box really is
  torso_height: 0.38          # m; raised there at activation (the box is reachable top-down from 0.38, docs/fetch.md#where-the-robot-stands)
  base_position: [0.08, 0.0]  # base_link in the world frame: the default box (centre x 0.70) is 0.62 m in front of it
  base_yaw: 0.0
  table_edge: 0.35            # x of the table's near edge in the world frame (the planner keeps the arm off the table from there)
  speed: 0.2                  # m/s of move_to's straight parts (out of and into the box); the tree gives its guarded lines their own
  transit_height: 0.25        # m above the table: the open fingertips cross the box this high (raise it for tall objects)

# gws-collect --config config.robot.yaml --out DIR --objects FILE: the paper's collection protocol on this robot
# (docs/devices.md#collecting-on-your-robot); FILE lists your objects: objects: [{name: ..., material: ...}, ...]
collect:
  put_away: place             # after an episode's last grasp a held object goes to a random pose in the box, put
                              # down there; drop: let fall from the lift height there (the paper's way)
  # set2: {only: [...]}       # Set 2: seven of YOUR objects over the materials (the default names shipped ones;
                              # {only: [], grasps: [0, 0]}: no Set 2)
