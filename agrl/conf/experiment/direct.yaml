# @package _global_
# The learned TD3 policy reaching the held-out targets by itself, with the VAE goal space:
# experiment=direct_learn's settings on top of the authors' (experiment=original), none of
# them in the paper or the authors' code; each is measured in docs/experiments.md.
#   agrl run experiment=direct   (the paper's robot, whose walls keep the whole pose:
#                                 env.sticky_walls=true)
#   agrl run 'experiment=[maze,direct]'   (and alley: the corridor maps, with a 2-D goal space)
defaults:
  - direct_learn
  - _self_

goal_space:
  model:
    latent_dim: 2              # dots' default; on the corridor maps the authors' 1-D latent
                               # decodes only half of the alley's targets to within reach
