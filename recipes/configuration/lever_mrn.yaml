# @package _global_
# The Metric Residual Network as the critics (not in the paper); its env steps take as long
# as the baseline's (bench/levers.py: 0.46x).
label: MRN-critic
learn:
  critic: mrn
  env_steps: 550400
