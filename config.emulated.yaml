# gws-run --sim --config config.emulated.yaml
# gws-collect --emulated --config config.emulated.yaml --out DIR: the collection on the devices, rehearsed here
# (docs/devices.md#collecting-on-your-robot)
# The simulated robot, but the gripper and the fingertip sensors go through the REAL drivers
# (gws.hal.robotiq, gws.hal.optoforce) talking to emulators of the devices that the simulator drives:
# a Modbus TCP server on 127.0.0.1 (a free port) for the Robotiq 3F, and OptoForce DAQ frames on ptys.
gripper:
  type: sim_robotiq
  link: tcp               # tcp: Modbus TCP on loopback; rtu: Modbus RTU (115200 8N1) on a pty pair
  activation_s: 0.2
  mode_change_s: 0.3

sensors:
  type: sim_optoforce
  layout: single          # single: three 1-channel DAQs (16-byte frames); quad: one 4-channel DAQ (34 bytes)
  speed: 10               # 100 samples/s, the rate the tree is tuned for
  filter: 4               # the DAQ's 15 Hz low-pass
  noise_std: 0.9          # N per axis at the DAQ's internal 1 kHz: ~0.2 N after the filter, as the sim sensors
