# Gaussian VAE goal space (paper section IV-B, eq. 5). Defaults: the paper's `dots` run
# (maze: latent_dim 1, hidden_sizes [256, 128, 64], epochs 5000, lr 3e-4, beta 2,
#  batch_size 256; arm: the same but epochs 500, beta 0.01, normalize false).
defaults:
  - base_vae  # the schema (agrl/conf/schema.py): types and choices checked
  - _self_
kind: vae                          # goal-model kind: vae | vqvae | joint
model:                             # GaussianVAE(goal_dim, **model); goal_dim comes from the env
  latent_dim: 2                    # size of the latent z, the code the policy is conditioned on
  hidden_sizes: [64, 64]           # encoder hidden widths; the decoder uses them reversed
  activation: relu                 # hidden activation: relu|elu|leaky_relu|selu|silu|gelu|mish|tanh|softplus
  decoder_log_var_clamp: [-2.0, 2.0]  # soft clamp of the decoder log-variance (normalised units); null: none
  normalize: true                  # standardise goal features with the archive's mean/std; false: raw units
loss:                              # VAELoss(model, **loss)
  beta: 10.0                       # weight of KL[q(z|s) || N(0, I)] (KL summed over latent dims, batch mean)
  reconstruction: gaussian_nll     # gaussian_nll: decoder NLL, learns the variance | mse: decoder mean only
  reduction: sum                   # reconstruction over the batch: sum (the original; fixes beta's meaning) | mean
train:                             # fit_goal_model(model, loss, goals, **train)
  epochs: 1000                     # passes over the archive
  batch_size: 1024                 # samples per Adam step
  lr: 1.0e-4                       # Adam learning rate (no weight decay)
