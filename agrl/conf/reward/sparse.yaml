# @package _global_
# Hindsight experience replay's reward (Andrychowicz et al., NeurIPS 2017; not in the paper):
# -1 until the state is within learn.success_threshold of mu_s(z) (goal-feature units), then 0.
# It needs relabelled goals to see a 0: learn.her={}.
reward: sparse
