# @package _global_
# AGRL-discrete (the paper's ablation): a VQ-VAE goal space; the policy sees a one-hot code.
defaults:
  - override /explore: go_explore
  - override /goal_space: vqvae
label: AGRL-discrete
