localization:
  model: ellipse
policy:
  initial:
    dz_high: 0.085
    type: random
