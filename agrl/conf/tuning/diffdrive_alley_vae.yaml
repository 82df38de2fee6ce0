# @package _global_
# The original code's VAE for the corridor maps (the authors' settings for them).
goal_space:
  model:
    latent_dim: 1
    hidden_sizes: [256, 128, 64]
  loss:
    beta: 2.0
  train:
    epochs: 5000
    lr: 3.0e-4
    batch_size: 256
