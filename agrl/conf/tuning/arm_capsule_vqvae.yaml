# @package _global_
# The VQ-VAE on the arm: the arm's learning settings (its default goal-model settings otherwise).
defaults:
  - arm_capsule_learning       # reward exp, sigma2 0.2 rad, learn.her=true
  - _self_
