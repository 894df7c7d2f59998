policy:
  initial:
    dz_high: 0.025
    type: random
