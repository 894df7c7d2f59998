policy:
  initial:
    dz_high: 0.125
    type: random
