# @package _global_
# LayerNorm critics with 4x the updates per env step on batches of 128 (not in the paper);
# its env steps take as long as the baseline's (bench/levers.py: 0.30x).
label: LayerNorm-4x-updates
learn:
  critic_layer_norm: true
  updates_per_step: 0.4
  batch_size: 128
  env_steps: 358400
