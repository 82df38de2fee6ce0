# @package _global_
# The reward replaced by minus the distance through the exploration archive (not in the
# paper); its env steps take as long as the baseline's (bench/levers.py: 0.87x).
label: geodesic-reward
learn:
  geodesic:
    mode: reward
  env_steps: 1049600
