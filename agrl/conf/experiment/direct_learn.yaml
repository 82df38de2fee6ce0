# @package _global_
# The learned TD3 policy reaching the held-out targets by itself (evaluated as the paper does:
# the target's code alone, from the fixed start; no planner, no distillation), on top of the
# authors' settings (experiment=original), for any goal space: experiment=direct without its
# VAE setting. None of the settings below is in the paper or the authors' code.
#   agrl run experiment=direct          the VAE (the method)
#   agrl run experiment=direct_vqvae    the VQ-VAE (the paper's discrete ablation)
defaults:
  - original
  - _self_

env:
  robot_frame_goal: true       # the decoded goal also in the robot's frame
  lasers: 16                   # range sensors in the observation
  sticky_walls: false          # a move undone on collision keeps its turn
learn:
  env_steps: 260000
  eval_every: 100000
  checkpoint_every: 100000
  start: archive               # training episodes start from archived states
  her: {}                      # hindsight relabelling
  geodesic:                    # potential-based shaping by the distance through explored space
    mode: shaping
    scale: 5.0
    heuristic_lambda: 0.5      # HuRL's short horizon behind that shaping
  critic_geodesic: true        # the critics (not the actor) see that distance and its direction
  noiseless:                   # a quarter of the robots from the start pose, without noise ...
    fraction: 0.25
  greedy:                      # the actor also regressed onto its critic's best sampled action
    weight: 10.0
    noiseless:                 # ... and that term also on where those robots went lately
      weight: 10.0
  actor_hidden: [256, 256]
  selection:                   # the actor that does best on validation targets is reported ...
    every: 25600
    final_actor_steps:         # ... among those too of more actor steps on the final critics
      steps: 3000
