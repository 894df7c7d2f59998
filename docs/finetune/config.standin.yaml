# The stand-in "other robot" of docs/finetune/REPORT.md: the same 3F and protocol with another make of
# fingertip sensor. Laid over config.yaml (a second --config):
#   gws-collect --config config.yaml --config docs/finetune/config.standin.yaml --out DIR ...
# Why these values (docs/finetune/REPORT.md#the-stand-in-robot):
gripper:
  pad_stiffness: 8000.0     # N/m: a softer, thicker silicone dome than the OptoForce's 2.5e4 (5 mm at 40 N per contact point)
  pad_damping: 6.0          # N s/m: the same loss factor on the softer dome (10 sqrt(8e3 / 2.5e4) = 5.7)
sensors:
  noise_std: 0.6            # N per axis: 3x the OptoForce's 0.2 (a cheaper capacitive / piezo-resistive sensor)
  bias_std: 0.5             # N per axis, drawn per connect: 10x (an uncompensated sensor; the tare before each grasp removes most of it)
  lowpass_hz: 15.0          # Hz: a slower DAQ filter than the 30 Hz one
