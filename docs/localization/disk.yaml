# The disk model instead of the ellipse (docs/localization.md#measured): the same scan and planner, each
# particle a disk, no pushes.
localization:
  model: disk
  push_weight: 0.0
