# gws-collect --protocol test: the stability test set, the paper's "580 trials on 20 unseen objects".
# Laid over config.yaml (and under any --config): the 20 test objects (Set A and Set B of test.yaml, none
# of them in training), 14-15 vision-style initial grasps each, each followed by one random re-grasp:
# 28-30 interactions an object, about 580 in all. The initial grasps, re-grasps, noise and recording are
# the training protocol's (collect.* of config.yaml); only the objects and the counts change. Set 2 is
# empty (no grasps), so a test collection holds set1 only.
collect:
  set1:
    objects: test.yaml
    only: []
    grasps: [14, 15]
    regrasps: [1, 1]
  set2:
    objects: test.yaml
    only: []
    grasps: [0, 0]
    regrasps: [0, 0]
