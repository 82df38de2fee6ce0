# @package _global_
# The original code's VAE for the arm: a 1-D latent over raw joint angles.
goal_space:
  model:
    latent_dim: 1
    hidden_sizes: [256, 128, 64]
    normalize: false
  loss:
    beta: 0.01
  train:
    epochs: 500
    lr: 3.0e-4
    batch_size: 256
