# @package _global_
# The paper's method as its text gives it, on the 7-DOF arm: goals from the prior of the
# arm's VAE (the authors' settings: a 1-D latent on raw joint angles), the -MSE reward of
# eq. 7, plain TD3 from the fixed start configuration, the paper's observation (7 joint
# angles + z), the authors' budget of 8000 episodes of 200 steps.
#   agrl run experiment=paper_arm
defaults:
  - override /env: arm_capsule
  - override /reward: mse
  - override /goal_space: vae
  - _self_

run_stages: [explore, discover, learn]
env:
  robot_frame_goal: false      # the paper's observation (no joint-space error appended)
goal_space:                    # the authors' code's VAE for the arm
  model:
    latent_dim: 1
    hidden_sizes: [256, 128, 64]
    normalize: false           # raw radians
  loss:
    beta: 0.01
  train:
    epochs: 500
    lr: 3.0e-4
    batch_size: 256
learn:
  goals: prior                 # the paper's text: z ~ p(z)
  start: fixed                 # the paper's text: plain TD3 from the start pose, no HER,
  her: null                    # the L2 critic loss, no guided episodes, a constant reward
  loss_function: l2
  guide: null
  sigma2_decay: null
  env_steps: 1600000           # the authors' budget: 8000 episodes of 200 steps
  warmup_frames: 12800         # one batch of 64 episodes of uniform random actions (the
                               # authors' scripts: 10-60 episodes)
  updates_per_step: 0.1        # 20 gradient steps after every 200-step episode
  batch_size: 256              # the authors' code's TD3 settings down to critic_hidden
  buffer_size: 1000000
  gamma: 0.99
  exploration_sigma: 0.2        # constant Gaussian noise (the authors' scripts: 0.2-0.4)
  exploration_sigma_end: 0.2
  actor_hidden: [64, 64]
  critic_hidden: [256, 256]
  eval_every: 400000
  checkpoint_every: 400000
