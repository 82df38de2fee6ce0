# @package _global_
# The paper's mse reward on `dots` with the VAE: the recipe that reaches the held-out targets
# (README, "The paper's mse reward, distilled"; none of these settings is in the paper). With
# the plain TD3 settings of agrl/conf/learn/td3.yaml (`~tuning_reward`) it reaches 0-4 %.
run_stages: [explore, discover, learn, distill]  # then distil the waypoint agent (agrl distill)
learn:
  env_steps: 400000            # the waypoint-following skill is there by 410k (6.5-6.7 min)
  eval_every: 100000
  checkpoint_every: 200000
  her: true                    # hindsight relabelling of every sampled goal ...
  her_ratio: 1.0
  loss_function: l1            # ... with an L1 critic loss: the mse reward's TD errors are
                               # heavy-tailed (far goals), and L2 lets them drown the near ones
env:
  robot_frame_scale: 25.0      # 10 units of robot-frame goal are 0.4 of input: the policy
                               # stops on its goal instead of circling it (100: 86-91.5 %)
  waypoints:                   # the distillation teacher's planner, chosen on other targets
    spacing: 20.0              # (learn.eval_seed=12345) among 15/20/25 x 10/20/40
    clearance_weight: 10.0
