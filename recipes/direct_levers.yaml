# Not one of the paper's figures: the learning levers that may let the TD3 policy reach the
# held-out targets directly, each alone on top of the authors' recipe (experiment=original:
# the DV robot, posterior goals, the annealed exp reward, plain TD3 from the fixed start) on
# `dots`, at equal wall-clock: each configuration (recipes/configuration/lever_*.yaml) gets
# the env steps that take it as long on one thread as 1.2M take the baseline, as
# bench/levers.py measured. None of the levers is in the paper.
#   agrl recipe direct_levers [overrides]      21 jobs, about 3.5 h on 2 cores
defaults:
  - config
  - override experiment: original
  - override hydra/launcher: joblib
  - _self_

recipe: direct_levers
threads: 1
learn:
  eval_every: 200000
  checkpoint_every: 200000

hydra:
  mode: MULTIRUN
  sweep:
    dir: ${hydra.runtime.cwd}/multirun/${recipe}
    subdir: ${label}/seed${seed}
  sweeper:
    params:  # seed first: seed 0 of every lever comes first, a screening before the rest
      seed: range(0,3)
      +configuration: lever_none,lever_geodesic_shaping,lever_geodesic_reward,lever_n_step,lever_mrn,lever_layer_norm_utd,lever_large_actor
