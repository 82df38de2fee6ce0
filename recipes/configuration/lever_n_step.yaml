# @package _global_
# 5-step TD targets (not in the paper); its env steps take as long as the baseline's
# (bench/levers.py: 0.94x).
label: n-step-5
learn:
  n_step: 5
  env_steps: 1126400
