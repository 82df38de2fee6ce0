# VQ-VAE goal space: the paper's discrete ablation (the policy sees a one-hot code).
# Defaults: the original implementation's `dots` run.
defaults:
  - base_vqvae  # the schema (agrl/conf/schema.py): types and choices checked
  - _self_
kind: vqvae                        # goal-model kind: vae | vqvae | joint
model:                             # VQVAE(goal_dim, **model); goal_dim comes from the env
  num_codes: 10                    # codebook size K: the policy sees a K-dim one-hot
  embedding_dim: 8                 # size of each codebook vector
  hidden_sizes: [64, 64]           # encoder hidden widths; the decoder uses them reversed
  activation: relu                 # hidden activation: relu|elu|leaky_relu|selu|silu|gelu|mish|tanh|softplus
  decoder_log_var_clamp: [-2.0, 2.0]  # soft clamp of the decoder log-variance (normalised units); null: none
  normalize: true                  # standardise goal features with the archive's mean/std; false: raw units
loss:                              # VQVAELoss(model, **loss)
  commitment: 0.25                 # weight of the commitment term ||z_e - sg(e)||^2
  reconstruction: mse              # mse (the original's ablation) | gaussian_nll (needed to learn the
                                   # decoder variance, i.e. for the log-likelihood reward)
  reduction: mean                  # reconstruction over the batch: mean (the original) | sum
  restart_dead_codes: true         # move codes no sample chose in an epoch onto encoder outputs of data
train:                             # fit_goal_model(model, loss, goals, **train)
  epochs: 700                      # passes over the archive
  batch_size: 256                  # samples per Adam step
  lr: 3.0e-4                       # Adam learning rate (no weight decay)
