# @package _global_
# The arm with the VQ-VAE goal space (the paper's discrete ablation): arm_her.yaml's learning,
# the VQ-VAE's own defaults (agrl/conf/goal_space/vqvae.yaml).
#   agrl run experiment=arm_vqvae
defaults:
  - arm_her
  - override /goal_space: vqvae
  - _self_
