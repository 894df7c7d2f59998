# The paper's baselines in place of the learned decision makers: `gws-run --sim --config config.baselines.yaml`.
# Encode computes nothing, Stability? lifts and judges by what the fingers feel after the hold (the observable
# lift test, docs/lift_check.md), Adjust draws uniform adjustments within the re-grasp ranges.
policy:
  encoder: none
  stability: lift_test
  regrasp: random
