# @package _global_
# The authors' recipe alone (experiment=original): the baseline of the direct_levers recipe,
# 1.2M env steps.
label: original
learn:
  env_steps: 1203200
