# @package _global_
# The `maze` corridor map with the authors' code's VAE for the corridor maps: a 1-D latent
# over the corridor, wider networks, a smaller KL weight and a longer fit than the `dots`
# defaults of agrl/conf/goal_space/vae.yaml. Learning keeps agrl/conf/learn/td3.yaml's settings.
#   agrl run experiment=maze            the paper's method on it: 'experiment=[maze,paper]'
defaults:
  - override /env: diffdrive_maze
  - override /goal_space: vae
  - _self_

goal_space:                    # all the authors' code's settings for the corridor maps
  model:
    latent_dim: 1
    hidden_sizes: [256, 128, 64]
  loss:
    beta: 2.0
  train:
    epochs: 5000
    lr: 3.0e-4
    batch_size: 256
env:
  action: wheels               # not the paper's robot: tuned and measured with raw wheel commands
