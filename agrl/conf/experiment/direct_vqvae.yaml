# @package _global_
# experiment=direct's learning with the VQ-VAE goal space of the paper's discrete ablation
# (Fig. 8): agrl/conf/goal_space/vqvae.yaml's defaults, the policy conditioned on a one-hot
# code drawn from the encoder's posterior of an archive state.
#   agrl run experiment=direct_vqvae
defaults:
  - direct_learn
  - override /goal_space: vqvae
  - _self_
