# The paper's Fig. 8 with agrl's recipe for the learned policy (experiment=direct, none of
# whose settings is the paper's): continuous (VAE, experiment=direct) against discrete
# (VQ-VAE, experiment=direct_vqvae) goal spaces on `dots`, 5 seeds at that recipe's budget of
# 260k env steps, where its learned policy has converged.
#   agrl recipe direct_goal_spaces [overrides]      10 jobs, then: agrl report multirun/direct_goal_spaces
defaults:
  - config
  - override hydra/launcher: joblib
  - _self_

recipe: direct_goal_spaces
label: direct ${goal_space.kind}
threads: 1

hydra:
  mode: MULTIRUN
  sweep:
    dir: ${hydra.runtime.cwd}/multirun/${recipe}
    subdir: ${goal_space.kind}/seed${seed}
  sweeper:
    params:  # seed first: both goal spaces of a seed run side by side
      seed: range(0,5)
      experiment: direct,direct_vqvae
