# agrl's main config: `agrl <stage> [group=choice] [key=value]` (Hydra overrides).
defaults:
  - base_config                # the schema (agrl/conf/schema.py): types and choices checked
  - reward: mse                # mse: -||s - mu_s(z)||^2 (paper eq. 7) | log: log q(s|z) (eq. 6)
                               # | distance: -||s - mu_s(z)|| (the original code's on the arm)
                               # | exp: exp(-||s - mu_s(z)|| / reward_sigma2) (the original code's)
                               # | sparse: -1 until within learn.success_threshold, then 0 (HER's)
  - env: diffdrive_dots        # diffdrive_dots | diffdrive_maze | diffdrive_alley | arm_capsule
                               # (the arm's default reward is exp: agrl/conf/env/arm_capsule.yaml)
  - explore: go_explore        # go_explore | random_walk | uniform
  - goal_space: vae            # vae | vqvae | joint
  - learn: td3
  - distill: dagger             # agrl distill: the waypoint agent taught to a goal-only policy
  - logger: csv                # csv | wandb | none (metric streams; metrics.csv is always written)
  - _self_
  # Named settings of a whole experiment, chosen on the command line and applied last (a
  # list applies several: 'experiment=[maze,paper]'); agrl/conf/experiment/ says where each
  # setting comes from. Without one, `agrl run` is the choices above with their own files'
  # settings (on `dots`: the VAE with agrl/conf/learn/td3.yaml's plain TD3, no HER).
  #   direct_distill: the learned policy alone (direct), then distilled (`make run`)
  #   direct: agrl's levers for the learned policy alone, on top of original
  #   dots_distill: the mse reward's recipe on `dots`, distilled
  #   maze | alley: the corridor maps with the authors' code's VAE for them
  #   arm: the arm's VAE, exp reward and HER | arm_vqvae | arm_joint: its other goal spaces
  #   | arm_her: the arm's learning settings alone
  #   paper | original: the paper's text / its authors' code on the mobile robot
  #   paper_arm | original_arm: the same on the arm
  #   smoke: budgets of seconds, to check an installation or a launcher
  - experiment: null

reward_sigma2: 100.0           # temperature of the exp reward, goal-feature units
recipe: adhoc                  # the experiment this run belongs to (recipes set it; wandb group)
label: ${env.name}-${explore.kind}-${goal_space.kind}-${reward}  # the configuration's name
seed: 0                        # seeds every generator of every stage
run_stages: [explore, discover, learn]  # what `agrl run` runs, in order (+ distill: the
                               # waypoint agent distilled after learning: experiment=direct_distill)
device: cpu                    # cpu | cuda | cuda:N
threads: null                  # torch CPU threads (null: torch's default, every core)
run_dir: ${agrl_run_dir:runs,${resume}}  # runs/<date>_<time>; with resume=true the latest
                               # run under runs/ (artifacts, figures, config.yaml)
resume: false                  # continue a killed run in run_dir: finished stages are skipped,
                               # learning goes on from its last checkpoint
cache: true                    # reuse a stage whose config and inputs are unchanged (from
                               # run_dir, else from cache_dir); false: always recompute
cache_dir: ${oc.env:AGRL_CACHE_DIR,runs/cache}  # outputs of finished stages, by stage key

hydra:
  run:
    dir: ${run_dir}
  sweep:
    # under the directory of the command, also for jobs that run elsewhere (a Ray worker
    # starts where its node's `ray start` ran)
    dir: ${hydra.runtime.cwd}/multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
  job:
    chdir: false
  output_subdir: .hydra
