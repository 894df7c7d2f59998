# The stand-in "other robot" of docs/finetune/REPORT.md: the same 3F, arm and protocol with another make of
# fingertip sensor, laid over config.yaml (a second --config):
#   gws-collect --config config.yaml --config docs/finetune/config.standin.yaml --out DIR ...
# The reasons for the values, and the pilot that chose them on training objects: REPORT.md#the-stand-in-robot.
gripper:
  pad_stiffness: 100000.0   # N/m: a stiff, thin-skinned tip (0.4 mm at 40 N per contact point) for the OptoForce's 2.5e4 dome
  pad_damping: 20.0         # N s/m: the same loss factor on the stiffer tip (10 sqrt(1e5 / 2.5e4) = 20)
sensors:
  noise_std: 1.5            # N per axis: 7.5x the OptoForce's 0.2 (4 % of a 40 N range: a low-cost piezo-resistive tip)
  bias_std: 1.0             # N per axis, drawn per connect: 20x (uncompensated; the tare before each grasp removes most of it)
  quantization: 0.1         # N per count: 10x coarser (a 10-bit reading of a +-50 N range)
