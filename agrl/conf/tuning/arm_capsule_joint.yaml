# @package _global_
# The paper's joint-space baseline: raw targets uniform over the iiwa 14 joint limits
# (+-170, 120, 170, 120, 170, 120, 175 degrees), not over the archive's box.
defaults:
  - arm_capsule_learning       # reward exp, sigma2 0.2 rad, learn.her=true
  - _self_
goal_space:
  model:
    low: [-2.9671, -2.0944, -2.9671, -2.0944, -2.9671, -2.0944, -3.0543]
    high: [2.9671, 2.0944, 2.9671, 2.0944, 2.9671, 2.0944, 3.0543]
