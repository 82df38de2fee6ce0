# @package _global_
# The original code's reward on the arm: -||s - mu_s(z)|| (goal-feature units: joint space).
reward: distance
