localization:
  model: ellipse
policy:
  initial:
    align_aspect: 1.5
    dz_high: 0.085
    type: random
  p_threshold: null
  regrasp:
    checkpoint: default
    step_xy: 0.025
    step_yaw_deg: 90.0
    step_z: 0.1
    type: learned
