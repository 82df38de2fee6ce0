# @package _global_
# The learned TD3 policy reaching the held-out targets by itself (evaluated as the paper does:
# the target's code alone, from the fixed start; no planner, no distillation), on top of the
# authors' settings (experiment=original), for any goal space: experiment=direct without its
# VAE setting. None of the settings below is in the paper or the authors' code; each is
# measured in docs/experiments.md.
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
  her: true                    # hindsight relabelling
  geodesic: shaping            # potential-based shaping by the distance through explored space
  geodesic_scale: 5.0
  heuristic_lambda: 0.5        # HuRL's short horizon behind that shaping
  critic_geodesic: true        # the critics (not the actor) see that distance and its direction
  greedy_actor_weight: 10.0    # the actor also regressed onto its critic's best sampled action
  noiseless_fraction: 0.25     # a quarter of the robots from the start pose, without noise ...
  greedy_actor_noiseless_weight: 10.0  # ... and that term also on where they went lately
  actor_hidden: [256, 256]
  select_every: 25600          # the actor that does best on validation targets is reported
  final_actor_steps: 3000      # ... among those too of more actor steps on the final critics
