# The defaults with a slower sweep (docs/localization.md#measured): 4 cm/s instead of 7.
scan:
  speed: 0.04
