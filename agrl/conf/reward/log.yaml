# @package _global_
# The paper's other reward (eq. 6): log q(s | z), the decoder's Gaussian log-likelihood.
reward: log
