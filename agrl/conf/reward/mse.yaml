# @package _global_
# The paper's reward (eq. 7): -||s - mu_s(z)||^2 in the goal model's normalised space. On `dots`
# with the VAE its learning recipe is experiment=dots_distill (agrl/conf/experiment/).
reward: mse
