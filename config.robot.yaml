# gws-run --config config.robot.yaml: the real robot (a file laid over config.yaml, like any --config file).
# Gripper and fingertip sensors only, so far: the arm section (the Fetch) comes with the Fetch driver, and
# until then gws-run refuses to start without --sim (arm: sim_wrist is simulated). `gws-check --config
# config.robot.yaml` checks what is here. Set-up, wiring, ports and the udev rule: docs/hardware.md.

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
    - [71.07, 69.00, 6.11]    # (HARDWARE.md B), a placeholder until yours are entered; a negative value
    - [71.07, 69.00, 6.11]    # flips that axis into the HAL's frame (z out of the pad, Fz > 0 when pressed)
  speed: 10                   # 100 samples/s (1: 1000, 3: 333, 33: 30, 100: 10)
  filter: 4                   # the DAQ's 15 Hz low-pass (0 none, 1 500 Hz, 2 150, 3 50, 5 5, 6 1.5)
  zero_on_connect: true       # zero the DAQs at connect; tare() works on the host in any case
  read_timeout_s: 0.05
  dead_timeout_s: 0.5         # no frame from a DAQ for 0.5 s = a dead sensor (an error, never a silent zero)
  config_timeout_s: 1.0
