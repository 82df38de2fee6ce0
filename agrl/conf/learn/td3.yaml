# Goal-conditioned TD3 on TorchRL's TD3Loss, Collector and replay buffer. Every key is
# described in the schema (agrl/conf/schema.py) and in docs/configuration.md, generated from
# it. Each lever that is not the paper's is a node, null when off (learn.her={} turns one on
# with its defaults, learn.her.ratio=1.0 with a setting of its own).
defaults:
  - base_td3  # the schema: types, choices, bounds and the rules between keys checked
  - _self_
env_steps: 1200000
num_envs: 64
goals: prior
start: ${env.train_start}
fixed_start_fraction: 0.0
warmup_frames: 64000
updates_per_step: 0.05
batch_size: 1024
buffer_size: 1500000
n_step: 1
gamma: 0.98
tau: 0.005
policy_noise: 0.2
noise_clip: 0.5
policy_delay: 2
loss_function: l2
actor_lr: 1.0e-3
actor_lr_end: null
critic_lr: 1.0e-3
exploration_sigma: 0.3
exploration_sigma_end: 0.1
actor_hidden: [64, 64]
critic_hidden: [256, 256]
critic: mlp
critic_embedding: 16
critic_layer_norm: false
critic_geodesic: false
actor_average: null
her: null
guide: null
sigma2_decay: null
geodesic: null
noiseless: null
greedy: null
selection: null
eval_every: 200000
eval_targets: 200
eval_seed: 20240101
success_threshold: ${env.success_threshold}
checkpoint_every: 400000
