# Go-Explore (paper Algo. 1) with agrl.modules.GoExploreCollector.
defaults:
  - base_go_explore  # the schema (agrl/conf/schema.py): types and choices checked
  - _self_
kind: go_explore               # go_explore | uniform
env_steps: 1000000             # env-step budget, all robots counted
num_envs: 64                   # robots returned to archive cells at each iteration
explore_steps: 100             # random steps after each return
repeat_action_prob: 0.98       # Go-Explore's sticky random actions
selection: frontier            # uniform | count | frontier | start (random walk, no return)
cell: ${env.cell}              # archive cell rule (per robot, in the env config)
