# @package _global_
# The `alley_right` corridor map with the authors' code's VAE for the corridor maps: the
# settings of maze.yaml on the other map.
#   agrl run experiment=alley           the paper's method on it: 'experiment=[alley,paper]'
defaults:
  - maze
  - override /env: diffdrive_alley
  - _self_
