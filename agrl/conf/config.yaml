# agrl's main config: `agrl <stage> [group=choice] [key=value]` (Hydra overrides).
defaults:
  - env: diffdrive_dots        # diffdrive_dots | diffdrive_maze | diffdrive_alley | arm_capsule
  - explore: go_explore        # go_explore | random_walk | uniform
  - goal_space: vae            # vae | vqvae | joint
  - learn: td3
  - _self_
  # Per-robot settings of the original code (e.g. the arm's 1-D latent), when they exist.
  - optional tuning: ${env}_${goal_space}

reward: mse                    # mse: -||s - mu_s(z)||^2 (paper eq. 7) | log: log q(s|z) (eq. 6)
seed: 0                        # seeds every generator of every stage
device: cpu                    # cpu | cuda | cuda:N
run_dir: runs/${now:%Y-%m-%d_%H-%M-%S}  # the run directory (artifacts, figures, config.yaml)
resume: false                  # continue a killed run in run_dir from its last checkpoint

hydra:
  run:
    dir: ${run_dir}
  sweep:
    dir: multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
  job:
    chdir: false
  output_subdir: .hydra
