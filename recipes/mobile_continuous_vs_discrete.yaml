# The paper's Fig. 8: continuous (VAE) against discrete (VQ-VAE) goal spaces on `dots`.
#   agrl recipe mobile_continuous_vs_discrete [overrides]
defaults:
  - config
  - override env: diffdrive_dots
  - override hydra/launcher: joblib
  - override tuning_reward: null  # the paper's TD3 settings, not the mse reward's recipe on dots
  - _self_

recipe: mobile_continuous_vs_discrete
threads: 1

hydra:
  mode: MULTIRUN
  sweep:
    dir: multirun/${recipe}
    subdir: ${label}/seed${seed}
  launcher:
    n_jobs: 2
  sweeper:
    params:
      +configuration: agrl,agrl_discrete
      seed: range(0,3)
