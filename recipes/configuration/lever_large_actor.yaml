# @package _global_
# A wider actor, 256-256 (the original's: 64-64; not in the paper); its env steps take as
# long as the baseline's (bench/levers.py: 0.88x).
label: actor-256-256
learn:
  actor_hidden: [256, 256]
  env_steps: 1062400
