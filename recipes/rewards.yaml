# The paper's Fig. 9: the -MSE reward (eq. 7) against the decoder log-likelihood (eq. 6)
# on `dots`, with AGRL's Go-Explore archive and VAE; plus the bounded exp(-d / sigma2) that
# the original code trained with. No experiment: agrl/conf/learn/td3.yaml's TD3 settings for
# every reward, not experiment=dots_distill's.
#   agrl recipe rewards [overrides]
defaults:
  - config
  - override env: diffdrive_dots
  - override hydra/launcher: joblib
  - _self_

recipe: rewards
label: AGRL ${reward}
threads: 1
env:
  action: wheels  # as the reports in reports/ were measured: raw wheel commands

hydra:
  mode: MULTIRUN
  sweep:
    dir: ${hydra.runtime.cwd}/multirun/${recipe}
    subdir: ${reward}/seed${seed}
  sweeper:
    params:
      reward: mse,log,exp
      seed: range(0,3)
