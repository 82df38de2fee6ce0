# @package _global_
# Budgets of seconds for every stage: checks an installation, a launcher or a cluster's setup
# end to end before the real thing. Its numbers mean nothing.
#   agrl run experiment=smoke
#   agrl recipe NAME experiment=smoke seed=0 hydra/launcher=submitit_local
cache: false                   # every job computes its own stages
env:
  max_steps: 20
explore:
  env_steps: 3200
  num_envs: 32
  explore_steps: 20
goal_space:
  train:
    epochs: 5
learn:
  env_steps: 640
  num_envs: 16
  warmup_frames: 320
  eval_every: 640
  checkpoint_every: 640
  eval_targets: 8
  batch_size: 64
  selection:                   # the selection and a few final actor steps run too, so that
    every: 640                 # experiment=[direct,smoke] stays a matter of seconds
    final_actor_steps:
      steps: 20
      validate_every: 10
distill:
  iterations: 1
  num_envs: 8
  steps_per_iteration: 5
