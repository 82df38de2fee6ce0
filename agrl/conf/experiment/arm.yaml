# @package _global_
# The arm with its VAE, as agrl trains it: arm_her.yaml's learning, and the authors' code's
# network and optimiser (hidden [256, 128, 64], 500 epochs, lr 3e-4, batch 256) but a 7-D
# latent over standardised joint angles instead of their 1-D latent over raw angles. The
# authors evaluated on their own training points, which lie on one scripted path; agrl's
# held-out targets spread over the capsule and the arm's self-motion, which a 1-D latent
# cannot express within the success threshold (measured in docs/experiments.md).
#   agrl run experiment=arm             the paper's settings: experiment=paper_arm
defaults:
  - arm_her
  - override /goal_space: vae
  - _self_

goal_space:
  model:
    latent_dim: 7              # not the paper's: tuned here (the authors' code: 1)
    hidden_sizes: [256, 128, 64]  # the authors' code's
    normalize: true            # not the paper's: tuned here (the authors' code: raw radians)
  loss:
    beta: 5.0                  # not the paper's: tuned here (the authors' code: 0.01)
  train:                       # the authors' code's
    epochs: 500
    lr: 3.0e-4
    batch_size: 256
