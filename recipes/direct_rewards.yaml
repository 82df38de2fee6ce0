# The paper's Fig. 9 with agrl's recipe for the learned policy (experiment=direct, none of
# whose settings is the paper's): the -MSE reward (eq. 7) against the decoder log-likelihood
# (eq. 6) on `dots`, beside the bounded exp(-d / sigma2) that recipe trains with (the authors'
# code's), 5 seeds at its budget of 260k env steps. The shaping by the distance through
# explored space is added to each reward alike.
#   agrl recipe direct_rewards [overrides]      15 jobs, then: agrl report multirun/direct_rewards
defaults:
  - config
  - override experiment: direct
  - override hydra/launcher: joblib
  - _self_

recipe: direct_rewards
label: direct ${reward}
threads: 1

hydra:
  mode: MULTIRUN
  sweep:
    dir: ${hydra.runtime.cwd}/multirun/${recipe}
    subdir: ${reward}/seed${seed}
  sweeper:
    params:
      seed: range(0,5)
      reward: exp,mse,log
