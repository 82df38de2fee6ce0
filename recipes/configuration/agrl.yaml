# @package _global_
# AGRL: Go-Explore archive -> Gaussian VAE goal space -> TD3 on goals from the VAE prior.
defaults:
  - override /explore: go_explore
  - override /goal_space: vae
label: AGRL
