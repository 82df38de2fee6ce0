# @package _global_
# The paper's joint-space baseline on the arm (no learned goal space): arm_her.yaml's learning,
# raw targets uniform over the iiwa 14's joint limits (its specification: +-170, 120, 170, 120,
# 170, 120, 175 degrees) instead of over the box of the explored states.
#   agrl run experiment=arm_joint
defaults:
  - arm_her
  - override /goal_space: joint
  - _self_

goal_space:
  model:
    low: [-2.9671, -2.0944, -2.9671, -2.0944, -2.9671, -2.0944, -3.0543]
    high: [2.9671, 2.0944, 2.9671, 2.0944, 2.9671, 2.0944, 3.0543]
