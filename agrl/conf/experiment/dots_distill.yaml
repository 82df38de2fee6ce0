# @package _global_
# The paper's mse reward on `dots` with the VAE, and the recipe that makes it reach the
# held-out targets: hindsight relabelling of every goal with an L1 critic loss, a finer
# robot-frame goal, then the waypoint agent distilled into a goal-only policy (agrl distill).
# None of these settings is in the paper or the authors' code: all are tuned here. `make run` runs it; without it, `agrl run` trains with the plain
# settings of agrl/conf/learn/td3.yaml.
#   agrl run experiment=dots_distill
defaults:
  - override /env: diffdrive_dots
  - override /goal_space: vae
  - override /reward: mse
  - _self_

run_stages: [explore, discover, learn, distill]  # then distil the waypoint agent
learn:
  env_steps: 400000            # not the paper's: tuned here (the waypoint skill is there by then)
  eval_every: 100000
  checkpoint_every: 200000
  her:                         # not the paper's: hindsight relabelling of every sampled goal ...
    ratio: 1.0
  loss_function: l1            # ... with an L1 critic loss: the mse reward's TD errors are
                               # heavy-tailed (far goals), and L2 lets them drown the near ones
env:
  action: wheels               # not the paper's robot: tuned and measured with raw wheel commands
  robot_frame_scale: 25.0      # not the paper's: 10 units of robot-frame goal are 0.4 of input,
                               # so the policy stops on its goal instead of circling it
  waypoints:                   # not the paper's: the distillation teacher's planner, chosen on
    spacing: 20.0              # other targets (learn.eval_seed=12345) among 15/20/25 x 10/20/40
    clearance_weight: 10.0
