# AGRL against AGRL- on the `alley` corridor map (the original code's 1-D latent VAE,
# agrl/conf/tuning/diffdrive_alley_vae.yaml).
#   agrl recipe alley [overrides]
defaults:
  - config
  - override env: diffdrive_alley
  - override hydra/launcher: joblib
  - _self_

recipe: alley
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
      +configuration: agrl,agrl_minus
      seed: range(0,3)
