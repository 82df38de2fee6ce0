# @package _global_
# The arm's VAE: the original code's network and optimiser (hidden [256, 128, 64], 500
# epochs, lr 3e-4, batch 256), but a 7-D latent over standardised joint angles instead of its
# 1-D latent over raw angles. The original evaluated on its own training points, which lie on
# one scripted path; agrl's held-out targets spread over the capsule and the arm's
# self-motion, and a 1-D latent decodes only 1 % of them within the 0.1 rad success threshold
# (7-D, beta 5: 97 %, with 51 % of decoded prior samples valid; see the README).
defaults:
  - arm_capsule_learning       # reward exp, sigma2 0.2 rad, learn.her=true
  - _self_
goal_space:
  model:
    latent_dim: 7
    hidden_sizes: [256, 128, 64]
    normalize: true
  loss:
    beta: 5.0
  train:
    epochs: 500
    lr: 3.0e-4
    batch_size: 256
