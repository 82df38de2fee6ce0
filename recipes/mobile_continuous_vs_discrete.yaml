# The paper's Fig. 8: continuous (VAE) against discrete (VQ-VAE) goal spaces on `dots`, with
# no experiment: agrl/conf/learn/td3.yaml's TD3 settings, not experiment=dots_distill's.
#   agrl recipe mobile_continuous_vs_discrete [overrides]
defaults:
  - config
  - override env: diffdrive_dots
  - override hydra/launcher: joblib
  - _self_

recipe: mobile_continuous_vs_discrete
threads: 1
env:
  action: wheels  # as the reports in reports/ were measured: raw wheel commands

hydra:
  mode: MULTIRUN
  sweep:
    dir: ${hydra.runtime.cwd}/multirun/${recipe}
    subdir: ${label}/seed${seed}
  sweeper:
    params:
      +configuration: agrl,agrl_discrete
      seed: range(0,3)
