# The paper's Fig. 7: AGRL, AGRL- and joint-space TD3 on the 7-DOF arm in its capsule, each
# with the arm's settings for its goal space: experiment arm for the VAE of AGRL and AGRL-
# (configuration/arm.yaml selects it), arm_joint for joint-space TD3 (joint_space.yaml).
#   agrl recipe manipulator [overrides]      then: agrl report multirun/manipulator
defaults:
  - config                     # agrl's main config (agrl/conf/config.yaml)
  - override hydra/launcher: joblib  # 2 jobs at once (agrl/conf/hydra/launcher/joblib.yaml)
  - _self_

recipe: manipulator
threads: 1                     # one core per job: the jobs run side by side
learn:
  env_steps: 1200000           # learn's main budget, not the other recipes' short one: the
                               # comparison of policies that have learned

hydra:
  mode: MULTIRUN
  sweep:
    # Under the directory of the command, also for jobs that run elsewhere (a Ray worker
    # starts where its node's `ray start` ran); no timestamp: re-running the recipe reuses
    # finished stages.
    dir: ${hydra.runtime.cwd}/multirun/${recipe}
    subdir: ${label}/seed${seed}
  sweeper:
    params:
      +configuration: '[agrl,arm],[agrl_minus,arm],joint_space'  # [a,b]: both in one job
      seed: range(0,5)
