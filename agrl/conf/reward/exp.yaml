# @package _global_
# The original code's bounded reward: exp(-||s - mu_s(z)|| / reward_sigma2) (goal-feature units).
reward: exp
