# AGRL against AGRL- on the `maze` corridor map (the original code's 1-D latent VAE,
# agrl/conf/tuning/diffdrive_maze_vae.yaml).
#   agrl recipe maze [overrides]
defaults:
  - config
  - override env: diffdrive_maze
  - override hydra/launcher: joblib
  - _self_

recipe: maze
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
