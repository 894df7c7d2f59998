localization:
  model: disk
  push_weight: 0.0
policy:
  initial:
    dz_high: 0.085
    type: random
