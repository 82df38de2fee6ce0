# AGRL against AGRL- on the `maze` corridor map, with the authors' code's 1-D latent VAE for
# the corridor maps (experiment maze, agrl/conf/experiment/maze.yaml).
#   agrl recipe maze [overrides]
defaults:
  - config
  - override experiment: maze
  - override hydra/launcher: joblib
  - _self_

recipe: maze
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
