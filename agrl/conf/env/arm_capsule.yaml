# The 7-DOF arm in the capsule (agrl.envs.BatchedArmEnv). Every key but `name` is a keyword
# argument of BatchedArmEnv, with its default; num_threads 0 uses every core.
defaults:
  - base_arm  # the schema (agrl/conf/schema.py): types and choices checked
  - override /reward@_global_.reward: exp  # the arm's default reward (reward=mse still wins)
  - _self_
name: arm
max_steps: 200
capsule_height: 0.32
capsule_radius: 0.04
orientation_tolerance: 0.25
num_threads: 0
cell:                          # Go-Explore archive rule (goal features: the 7 joint angles, rad)
  kind: distance
  threshold: 0.15              # 870 cells cover the whole capsule height by 200k steps
uniform_states: 1870           # AGRL-'s sample count (the Go-Explore archive at 500k steps)
success_threshold: 0.1         # evaluation: a target is reached within 0.1 rad (joint-space L2)
robot_frame_goal: true         # learning: append the joint-space error (decoded goal - joints)
                               # to the observation (RobotFrameGoal(rotate=False))
robot_frame_scale: 0.5         # ... divided by this (rad)
train_start: fixed             # learning: episodes start from q0 (the arm has no start pool)
