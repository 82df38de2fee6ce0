# @package _global_
# Joint-space goal-conditioned TD3 (the paper's arm baseline): raw targets uniform over the
# arm's joint limits, no learned goal space (experiment arm_joint). The uniform states only set
# the goal normaliser.
defaults:
  - override /explore: uniform
  - override /experiment: arm_joint
label: joint-space-TD3
