# @package _global_
# AGRL- (the paper's baseline): the VAE is fitted on states sampled uniformly over the state
# box, obstacles and constraints ignored, instead of on the Go-Explore archive.
defaults:
  - override /explore: uniform
  - override /goal_space: vae
label: AGRL-
