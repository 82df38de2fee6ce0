# @package _global_
# experiment=direct, then its learned policy aimed at waypoints planned through the archive
# (the teacher) distilled into one policy given only the target's code (agrl distill). The
# distillation is not in the paper; `eval.json` keeps the learned policy's own success beside
# the student's in `distill.json`. `make run` runs it.
#   agrl run experiment=direct_distill
defaults:
  - direct
  - _self_

run_stages: [explore, discover, learn, distill]
distill:
  iterations: 6                # DAgger rounds, fewer than the default 30: make run's time
                               # (a round takes 50-100 s on 2 cores with the range sensors)
