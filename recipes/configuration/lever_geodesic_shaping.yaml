# @package _global_
# Potential-based shaping with the distance through the exploration archive (not in the
# paper); its env steps take as long as the baseline's (bench/levers.py: 0.75x).
label: geodesic-shaping
learn:
  geodesic:
    mode: shaping
  env_steps: 896000
