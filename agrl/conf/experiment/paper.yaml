# @package _global_
# The paper's method as its text gives it (section IV), on the mobile robot: training goals
# z ~ N(0, I) from the VAE prior, the -MSE reward of eq. 7, plain TD3 (no HER, the L2 critic
# loss), every episode from the robot's fixed start pose, the paper's observation
# [x/600, y/600, cos theta, sin theta] + z. Where the text gives no number, the authors'
# code's (original.yaml): their robot, budget and TD3 settings.
#   agrl run experiment=paper      on a corridor map with its VAE: 'experiment=[maze,paper]'
defaults:
  - override /reward: mse
  - override /goal_space: vae
  - _self_

run_stages: [explore, discover, learn]
env:
  action: dv                   # the authors' robot: (turn, speed) through their DV controller
  robot_frame_goal: false      # the paper's observation (no goal in the robot frame)
learn:
  goals: prior                 # "we sample a new skill/goal z' ~ p(z)"
  start: fixed                 # the paper's text: plain TD3 from the start pose, no HER,
  her: null                    # the L2 critic loss, no guided episodes, a constant reward
  loss_function: l2
  guide: null
  sigma2_decay: null
  env_steps: 4800000           # the authors' dots budget: 24,000 episodes of 200 steps
  warmup_frames: 12000         # 60 episodes of uniform random actions
  updates_per_step: 0.1        # 20 gradient steps after every 200-step episode
  batch_size: 256              # the authors' code's TD3 settings down to critic_hidden
  buffer_size: 1000000
  gamma: 0.99
  exploration_sigma: 0.4       # constant Gaussian exploration noise
  exploration_sigma_end: 0.4
  actor_hidden: [64, 64]
  critic_hidden: [256, 256]
  eval_every: 400000
  checkpoint_every: 400000
