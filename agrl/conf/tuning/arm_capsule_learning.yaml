# @package _global_
# Learning on the arm, for every goal space (included by the arm's tuning files): the
# original code's bounded reward exp(-d / 0.2 rad) (the arm's default reward, chosen in
# agrl/conf/env/arm_capsule.yaml) and hindsight relabelling. With the paper's mse reward
# (and HER) the VAE policy reached 11.5 % at 300k env steps, against 79 % at 400k with these
# (README, "The arm").
reward_sigma2: 0.2
learn:
  her: true
