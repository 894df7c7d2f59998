policy:
  initial:
    dz_high: 0.045
    type: random
