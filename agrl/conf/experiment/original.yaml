# @package _global_
# The paper's method as its authors' code runs it on the mobile robot: the settings of
# paper.yaml, except where the code differs from the text: each episode's goal code is
# drawn from the encoder's posterior of a uniformly drawn archive state (not the prior), and
# the reward is exp(-d / sigma2) in map units with sigma2 = 100, multiplied by 0.85 every
# 4000 episodes (the rewards already stored follow).
#   agrl run experiment=original   on a corridor map with its VAE: 'experiment=[maze,original]'
defaults:
  - paper
  - override /reward: exp
  - _self_

reward_sigma2: 100.0
learn:
  goals: posterior
  sigma2_decay:
    factor: 0.85
    episodes: 4000
