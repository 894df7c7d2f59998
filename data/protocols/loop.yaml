# gws-collect --protocol loop: re-grasp data in the closed loop's own regime, for pi_regrasp.
# Laid over config.yaml (and under any --config). The paper's protocol lifts every grasp and drops the
# object before the re-grasp, and its initial grasps come from the vision policy; the tree's loop instead
# grasps at random around the location estimate, decides before the lift and, on "unstable", lets go and
# adjusts. Here: every training object (never the test objects), 40 random initial grasps around its true
# position (the oracle location), each let go before the lift and followed by one random re-grasp that is
# lifted and labelled: ~2,080 (H before, adjustment, outcome) pairs in the regime the policy acts in.
collect:
  initial: random
  lift_all: false
  set1:
    objects: train.yaml
    only: []
    grasps: [40, 40]
    regrasps: [1, 1]
  set2:
    objects: train.yaml
    only: []
    grasps: [0, 0]
    regrasps: [0, 0]
