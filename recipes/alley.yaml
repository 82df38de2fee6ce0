# AGRL against AGRL- on the `alley` corridor map, with the authors' code's 1-D latent VAE for
# the corridor maps (experiment alley, agrl/conf/experiment/alley.yaml).
#   agrl recipe alley [overrides]
defaults:
  - config
  - override experiment: alley
  - override hydra/launcher: joblib
  - _self_

recipe: alley
threads: 1

hydra:
  mode: MULTIRUN
  sweep:
    dir: ${hydra.runtime.cwd}/multirun/${recipe}
    subdir: ${label}/seed${seed}
  sweeper:
    params:
      +configuration: agrl,agrl_minus
      seed: range(0,3)
