localization:
  model: ellipse
policy:
  initial:
    align_aspect: 0.0
    dz_high: 0.085
    type: random
