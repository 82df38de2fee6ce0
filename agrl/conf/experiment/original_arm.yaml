# @package _global_
# The paper's method as its authors' code runs it on the arm: the settings of paper_arm.yaml,
# with each episode's goal code drawn from the encoder's posterior of an archive state and the
# reward -||q - q*||, the joint-space distance to the decoded target.
#   agrl run experiment=original_arm
defaults:
  - paper_arm
  - override /reward: distance
  - _self_

learn:
  goals: posterior
