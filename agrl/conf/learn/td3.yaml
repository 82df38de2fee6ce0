# Goal-conditioned TD3 (paper section IV-C) on TorchRL's TD3Loss, Collector and replay buffer.
defaults:
  - base_td3  # the schema (agrl/conf/schema.py): types and choices checked
  - _self_
env_steps: 1200000             # training budget, all robots counted (about 13 min on 2 CPU cores)
num_envs: 64                   # robots stepped in parallel by the collector
goals: prior                   # training goals: prior: z ~ N(0, I), decoded (the paper's text) |
                               # posterior: z ~ q(z|x) of an archive state x drawn uniformly (the
                               # original code's) | learned_prior: a Gaussian mixture fitted to
                               # the archive's encodings (VAE only; not in the paper);
                               # evaluation always gives the target's code
start: ${env.train_start}      # fixed: every episode from the env's start pose | archive: from
                               # archived states (Go-Explore's free set_state); eval stays fixed
fixed_start_fraction: 0.0      # with start=archive, about this share of the episodes still starts
                               # from the start pose, where evaluation starts (not in the paper)
noiseless_fraction: 0.0        # share of the training robots whose every episode starts from
                               # the start pose and acts with the actor alone, no exploration
                               # noise, as evaluation does: the places where the deterministic
                               # actor gets stuck enter the replay buffer (not in the paper)
warmup_frames: 64000           # uniform random actions before the policy acts
updates_per_step: 0.05         # gradient steps per env step (the original: 20 per 200-step episode)
batch_size: 1024               # transitions per gradient step
buffer_size: 1500000           # replay capacity (transitions; >= env_steps for learn.her)
her: false                     # hindsight relabelling (TorchRL's HERReplayBuffer; not in the paper)
her_ratio: 0.8                 # share of each sampled batch whose goal is relabelled (1.0: all;
                               # the paper's mse reward learns best so, with l1:
                               # experiment=dots_distill)
her_strategy: future           # future | final | episode | random
guide_fraction: 0.0            # share of training episodes whose behaviour follows waypoints
                               # planned through the archive to their goal (env.waypoints'
                               # planner; stored with their own goal; not in the paper; 0: off)
sigma2_decay: 1.0              # the exp reward's reward_sigma2 is multiplied by this every ...
sigma2_decay_episodes: 4000    # ... this many training episodes (the original: 0.85 every 4000;
                               # 1.0: constant); sampled rewards are recomputed at the current one
n_step: 1                      # steps per TD target: sum_{j<k} gamma^j r + gamma^k Q(s_{t+k})
                               # (not in the paper; the rewards are recomputed from the steps'
                               # achieved goals after relabelling or annealing; 1: TD3's own)
geodesic: none                 # sampled rewards from the distance d through explored space (the
                               # path cost over env.waypoints' archive graph; not in the paper):
                               # none | shaping: r + gamma Phi(s') - Phi(s), Phi = -d / scale
                               # (potential-based: the optimal policy is kept) | reward: the
                               # reward replaced by -d(s', g) / scale
geodesic_scale: 100.0          # ... that scale: goal-feature units of distance per unit
heuristic_lambda: 1.0          # HuRL's horizon (Cheng et al., NeurIPS 2021; not in the paper):
                               # the TD target discounts by heuristic_lambda * gamma, the shaping
                               # keeps gamma, so the potential stands in for the value beyond the
                               # short horizon; needs geodesic=shaping (1.0: off)
gamma: 0.98                    # discount (time-limit ends bootstrap: truncated, not terminated)
tau: 0.005                     # target-network soft-update rate
policy_noise: 0.2              # TD3 target-policy smoothing noise (std)
noise_clip: 0.5                # ... and its clip
policy_delay: 2                # critic steps per actor step
loss_function: l2              # critic regression loss: l2 (the original TD3) | smooth_l1 | l1
actor_lr: 1.0e-3
actor_lr_end: null             # the actor's rate annealed linearly to this over the budget's
                               # actor steps (not in the paper; null: constant)
critic_lr: 1.0e-3
exploration_sigma: 0.3         # std of the Gaussian exploration noise at the start ...
exploration_sigma_end: 0.1     # ... annealed linearly to this over the budget
actor_hidden: [64, 64]         # the original's actor
critic_hidden: [256, 256]      # the original's twin critics
critic: mlp                    # mlp (the original's) | mrn: the Metric Residual Network, Q = b -
                               # a quasimetric between embeddings of (s, a) and g (Liu et al.,
                               # AAAI 2023; not in the paper)
critic_embedding: 16           # ... its embedding size
critic_layer_norm: false       # LayerNorm after each hidden layer of the MLP critics (for high
                               # updates_per_step; not in the paper)
critic_geodesic: false         # the MLP critics also see the distance through explored space
                               # (as learn.geodesic's) and its direction in the robot's frame,
                               # in training only: the actor acts on its observation and the
                               # goal's code alone (asymmetric actor-critic, Pinto et al. 2018;
                               # not in the paper; needs env.waypoints)
greedy_actor_weight: 0.0       # a second actor loss, this times the squared distance to the
                               # first critic's best of greedy_actor_candidates uniform actions
                               # and the actor's own, on greedy_actor_states states of each
                               # batch: it leaves where the critic is flat round the actor's
                               # action (Simmons-Edler et al. 2019; not in the paper; 0: off)
greedy_actor_candidates: 32    # ... uniform actions per state
greedy_actor_states: 256       # ... states per batch
greedy_actor_noiseless_weight: 0.0  # the same term, this times, on greedy_actor_states of the
                               # last greedy_actor_noiseless_states transitions of the robots
                               # without noise (learn.noiseless_fraction): where the evaluated
                               # actor stops, which replayed states seldom show (not in the
                               # paper; 0: off)
greedy_actor_noiseless_states: 12800  # ... how many of their latest transitions are kept
actor_average: 0.0             # decay of a moving average of the actor's weights, updated after
                               # every actor step; the average is the actor evaluated, selected
                               # and saved, the actor itself still explores and is trained
                               # (weight averaging, Nikishin et al. 2018; not in the paper; 0: off)
eval_every: 200000             # env steps between evaluations on the held-out targets
eval_targets: 200              # held-out targets from env.sample_valid_goals (never the archive)
eval_seed: 20240101            # their fixed seed: every run evaluates on the same targets
success_threshold: ${env.success_threshold}  # final distance counted as success
checkpoint_every: 400000       # env steps between atomic checkpoints (resume=true continues)
select_every: 0                # env steps between evaluations on validation targets of their
                               # own; the actor that did best there (and at the end) is the one
                               # evaluated, reported and saved (model selection; not in the
                               # paper; 0: the last actor)
select_seed: 20240202          # ... their seed (not eval_seed: the held-out targets only measure)
final_actor_steps: 0           # after the budget, this many more actor steps on the final critics
                               # (frozen), the actor validated every final_validate_every of them
                               # for the selection too: a policy's success moves a lot between
                               # nearby actors even on a fixed critic (needs select_every; not in
                               # the paper; 0: none)
final_validate_every: 250      # ... actor steps between those validations
