# agrl's main config: `agrl <stage> [group=choice] [key=value]` (Hydra overrides).
defaults:
  - reward: mse                # mse: -||s - mu_s(z)||^2 (paper eq. 7) | log: log q(s|z) (eq. 6)
                               # | distance: -||s - mu_s(z)|| (the original code's on the arm)
                               # | exp: exp(-||s - mu_s(z)|| / reward_sigma2) (the original code's)
  - env: diffdrive_dots        # diffdrive_dots | diffdrive_maze | diffdrive_alley | arm_capsule
                               # (the arm's default reward is exp: agrl/conf/env/arm_capsule.yaml)
  - explore: go_explore        # go_explore | random_walk | uniform
  - goal_space: vae            # vae | vqvae | joint
  - learn: td3
  - distill: dagger             # agrl distill: the waypoint agent taught to a goal-only policy
  - logger: csv                # csv | wandb | none (metric streams; metrics.csv is always written)
  - _self_
  # Per-robot settings (the corridor maps' VAE; the arm's VAE and HER), when they exist.
  - optional tuning: ${env}_${goal_space}
  # Per-robot learning recipes of a reward (the mse reward's on `dots`), when they exist;
  # `~tuning_reward` on the command line leaves them out (the paper's TD3 settings).
  - optional tuning_reward: ${env}_${goal_space}_${reward}
  # Named settings of a whole experiment, chosen on the command line and applied last:
  # paper | original (the paper's text / its authors' code, mobile robot) | paper_arm |
  # original_arm; agrl/conf/experiment/ says where each setting comes from.
  - experiment: null

reward_sigma2: 100.0           # temperature of the exp reward, goal-feature units
recipe: adhoc                  # the experiment this run belongs to (recipes set it; wandb group)
label: ${env.name}-${explore.kind}-${goal_space.kind}-${reward}  # the configuration's name
seed: 0                        # seeds every generator of every stage
run_stages: [explore, discover, learn]  # what `agrl run` runs, in order (+ distill: the
                               # waypoint agent distilled after learning, as on `dots` with mse)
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
    dir: multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
  job:
    chdir: false
  output_subdir: .hydra
