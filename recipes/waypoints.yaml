# Not one of the paper's figures: the mobile robot's best measured setting, over seeds.
# AGRL on `dots` with the original code's exp(-d / sigma2) reward and hindsight relabelling,
# evaluated as the paper does (eval/...) and following waypoints planned through the
# exploration archive (eval_waypoints/...), at a third of the main budget (the waypoint
# success plateaued from 205k steps on in the single-seed runs of the README).
#   agrl recipe waypoints [overrides]
defaults:
  - config
  - override env: diffdrive_dots
  - override reward: exp
  - override hydra/launcher: joblib
  - _self_

recipe: waypoints
label: AGRL exp HER
threads: 1
env:
  action: wheels  # as the reports in reports/ were measured: raw wheel commands
learn:
  her: {}
  env_steps: 400000
  eval_every: 100000
  checkpoint_every: 200000

hydra:
  mode: MULTIRUN
  sweep:
    dir: ${hydra.runtime.cwd}/multirun/${recipe}
    subdir: seed${seed}
  sweeper:
    params:
      seed: range(0,3)
