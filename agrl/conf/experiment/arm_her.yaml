# @package _global_
# Learning on the 7-DOF arm, for every goal space: the authors' code's bounded reward
# exp(-d / 0.2 rad) (the arm's default reward, agrl/conf/env/arm_capsule.yaml) with hindsight
# relabelling, their batch of 256, and the actor selected on validation targets. The goal
# space keeps its own defaults: arm.yaml, arm_vqvae.yaml and arm_joint.yaml add their goal
# space's settings on the arm.
#   agrl run experiment=arm_her [goal_space=...]
defaults:
  - override /env: arm_capsule
  - _self_

reward_sigma2: 0.2             # the authors' code's temperature on the arm (rad)
learn:
  her: {}                      # not the paper's: tuned here
  batch_size: 256              # the authors' code's (learn's default: 1024): the updates are
                               # most of the arm's training time, and a smaller batch is cheaper
  selection:                   # the actor that does best on validation targets is reported
    every: 100000              # (not in the paper)
