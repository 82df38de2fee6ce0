# @package _global_
# Joint-space goal-conditioned TD3 (the paper's arm baseline): raw targets uniform over the
# joint limits (agrl/conf/tuning/arm_capsule_joint.yaml), no learned goal space. The uniform
# states only set the goal normaliser.
defaults:
  - override /explore: uniform
  - override /goal_space: joint
label: joint-space-TD3
