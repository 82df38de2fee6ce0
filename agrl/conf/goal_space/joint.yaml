# Raw-goal baseline: the identity goal model (the policy sees the goal features themselves).
defaults:
  - base_joint  # the schema (agrl/conf/schema.py): types and choices checked
  - _self_
kind: joint                        # goal-model kind: vae | vqvae | joint
model:                             # IdentityGoalModel(goal_dim, **model); goal_dim comes from the env
  low: null                        # lower corner of the uniform goal prior (goal units); null: archive minimum
  high: null                       # upper corner of the uniform goal prior (goal units); null: archive maximum
  log_var: 0.0                     # constant decoder log-variance (normalised units) for the log reward
  normalize: true                  # standardise goal features with the archive's mean/std; false: raw units
train:                             # fit_goal_model(model, None, goals, **train)
  epochs: 0                        # nothing to train: fitting only sets the normaliser and the box
