# The paper's Fig. 9: the -MSE reward (eq. 7) against the decoder log-likelihood (eq. 6)
# on `dots`, with AGRL's Go-Explore archive and VAE; plus the bounded exp(-d / sigma2) that
# the original code trained with.
#   agrl recipe rewards [overrides]
defaults:
  - config
  - override env: diffdrive_dots
  - override hydra/launcher: joblib
  - override tuning_reward: null  # the paper's TD3 settings, not the mse reward's recipe on dots
  - _self_

recipe: rewards
label: AGRL ${reward}
threads: 1

hydra:
  mode: MULTIRUN
  sweep:
    dir: multirun/${recipe}
    subdir: ${reward}/seed${seed}
  launcher:
    n_jobs: 2
  sweeper:
    params:
      reward: mse,log,exp
      seed: range(0,3)
