"""The learning stage's parts, built from the config: the training env and its start states,
the agent (actor, twin critics, exploration noise, TD3 update), the replay buffer, the
collector (planner-guided with ``learn.guide``), the rewrites of sampled transitions
(rewards kept current, the distance through explored space) and the noiseless robots' states."""

from __future__ import annotations

import dataclasses
import warnings
from pathlib import Path
from typing import Any

import torch
from omegaconf import DictConfig, OmegaConf
from tensordict.nn import TensorDictModule, TensorDictSequential
from tensordict.utils import NestedKey
from torchrl.collectors import Collector
from torchrl.data import HERReplayBuffer, LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs import InitTracker

from agrl.explore import ARCHIVE_DIR
from agrl.factories import POLICY_GOAL, make_planner, make_stage_goal_env, waypoint_options
from agrl.modules import (
    CellArchive,
    GeodesicFeatures,
    GeodesicReward,
    GeodesicRewrites,
    GoalModel,
    GoalRelabeler,
    GuidedCollectionPolicy,
    NStepTransitions,
    SampledRewards,
    TD3Update,
    make_exploration_policy,
    make_goal_sampler,
    make_td3_actor_critic,
)
from agrl.modules.learn.geodesic import GEODESIC_DISTANCE_KEY, GEODESIC_FEATURES
from agrl.seeding import stream_seed


@dataclasses.dataclass
class Agent:
    """The learner: the actor and twin critics, the exploring behaviour policy (the actor
    with Gaussian noise) and the TD3 update over them."""

    actor: TensorDictModule
    critic: TensorDictModule
    policy: TensorDictSequential
    update: TD3Update

    @property
    def evaluated_actor(self) -> TensorDictModule:
        """The actor that is evaluated, selected and saved: the moving average of the
        actor's weights with ``learn.actor_average``, else the actor."""
        return self.update.averaged_actor


def load_archive(cfg: DictConfig, run_dir: Path) -> CellArchive | None:
    """The exploration archive, when training starts or goals, guided episodes or evaluation
    waypoints need it."""
    learn = cfg.learn
    if learn.start not in ("fixed", "archive"):
        raise ValueError(f"learn.start={learn.start!r}: expected 'fixed' or 'archive'")
    needed = (
        learn.start == "archive"
        or learn.goals != "prior"
        or learn.guide is not None
        or learn.geodesic is not None
        or learn.critic_geodesic
    )
    if not needed and waypoint_options(cfg) is None:
        return None
    return CellArchive.load(run_dir / ARCHIVE_DIR)


def make_guide(
    cfg: DictConfig, env: Any, policy: Any, archive: CellArchive | None
) -> GuidedCollectionPolicy | None:
    """The planner-guided collection policy of ``learn.guide`` (None when off)."""
    if cfg.learn.guide is None:
        return None
    options = cfg.env.waypoints
    env.append_transform(InitTracker())  # marks the episode starts the guide plans at
    return GuidedCollectionPolicy(
        policy,
        GoalRelabeler(env),
        make_planner(options, archive.goals),
        options.reach_radius,
        cfg.learn.guide.fraction,
        seed=stream_seed(cfg.seed, "learn", "guide"),
    )


START_CHOICES = ("fixed", "archive")  # learn.start, distill.start


def start_states(
    cfg: DictConfig,
    archive: CellArchive | None,
    env: Any,
    setting: str = "learn.start",
    fixed_fraction: float = 0.0,
    pinned: int = 0,
) -> None:
    """Makes ``env``'s episodes start from the archive's valid states when the config's
    ``setting`` (``learn.start``, ``distill.start``) is ``archive``; ``fixed`` leaves the
    env's start pose. With ``archive``, about ``fixed_fraction`` of the episodes (in [0, 1))
    still start from the start pose (copies of it join the pool the starts are drawn from),
    and so do all episodes of the first ``pinned`` robots."""
    start = OmegaConf.select(cfg, setting)
    if start not in START_CHOICES:
        raise ValueError(f"{setting}={start!r}: expected 'fixed' or 'archive'")
    if start == "fixed":
        return
    base = env.base_env
    if not hasattr(base, "set_start_states"):
        raise ValueError(f"{setting}=archive is not supported by {type(base).__name__}")
    states = archive.env_states["state"]
    # An exploration that ignores obstacles (explore=uniform, AGRL-) archives poses the robot
    # cannot be in; episodes start from the others.
    valid = base.is_valid_state(states).to(states.device)
    if not valid.any():
        raise ValueError(
            f"{setting}=archive: none of the archive's {len(states)} states is a valid start "
            f"(explore={cfg.explore.kind}); use {setting}=fixed"
        )
    if not valid.all():
        warnings.warn(
            f"{setting}=archive: {int((~valid).sum())} of the archive's {len(states)} states "
            f"are not valid starts (explore={cfg.explore.kind}); episodes start from the other "
            f"{int(valid.sum())}",
            stacklevel=2,
        )
    states = states[valid]
    if fixed_fraction:
        copies = round(fixed_fraction / (1.0 - fixed_fraction) * len(states))
        start = torch.as_tensor(base.grid.start, dtype=states.dtype, device=states.device)
        states = torch.cat((states, start.expand(max(copies, 1), 3)))
    base.set_start_states(states, pinned=pinned)


def make_train_env(cfg: DictConfig, goal_model: GoalModel, archive: CellArchive | None) -> Any:
    """The training env: ``learn.num_envs`` robots with the goal transform drawing each
    episode's goal from the sampler of ``learn.goals``, starting where ``learn.start`` says."""
    sampler = make_goal_sampler(
        cfg.learn.goals,
        goal_model,
        archive.goals if archive is not None else None,
        seed=stream_seed(cfg.seed, "learn", "prior_fit"),
    )
    env = make_stage_goal_env(cfg, goal_model, cfg.learn.num_envs, "learn", sampler)
    start_states(
        cfg,
        archive,
        env,
        fixed_fraction=cfg.learn.fixed_start_fraction,
        pinned=noiseless_robots(cfg),
    )
    return env


def noiseless_robots(cfg: DictConfig) -> int:
    """How many training robots run as evaluation does (``learn.noiseless``)."""
    noiseless = cfg.learn.noiseless
    return 0 if noiseless is None else round(noiseless.fraction * cfg.learn.num_envs)


def make_actor_critic(cfg: DictConfig, env: Any) -> tuple[TensorDictModule, TensorDictModule]:
    """The actor and twin critics of ``learn.actor_hidden``/``critic_hidden`` for ``env``'s
    observation, policy goal and action (the networks ``actor.pt`` holds the actor of)."""
    return make_td3_actor_critic(
        env.observation_spec["observation"].shape[-1],
        env.observation_spec[POLICY_GOAL].shape[-1],
        env.action_spec,
        actor_hidden=tuple(cfg.learn.actor_hidden),
        critic_hidden=tuple(cfg.learn.critic_hidden),
        critic=cfg.learn.critic,
        critic_embedding=cfg.learn.critic_embedding,
        critic_layer_norm=cfg.learn.critic_layer_norm,
        critic_features_dim=GEODESIC_FEATURES if cfg.learn.critic_geodesic else 0,
        goal_key=POLICY_GOAL,
        device=cfg.device,
    )


def make_agent(cfg: DictConfig, env: Any, goal_model: GoalModel) -> Agent:
    """The actor-critic of ``learn.actor_hidden``/``critic_hidden``, its exploration noise
    (``learn.exploration_sigma`` annealed to ``exploration_sigma_end`` over the run) and
    TorchRL's TD3 loss with its optimisers (the actor's rate annealed to
    ``learn.actor_lr_end`` over the run's actor steps when set)."""
    learn = cfg.learn
    actor, critic = make_actor_critic(cfg, env)
    policy = make_exploration_policy(
        actor,
        env.action_spec,
        learn.exploration_sigma,
        sigma_end=learn.exploration_sigma_end,
        annealing_num_steps=learn.env_steps,
    )
    update = TD3Update(
        actor,
        critic,
        env.action_spec,
        gamma=td_discount(learn),
        tau=learn.tau,
        policy_noise=learn.policy_noise,
        noise_clip=learn.noise_clip,
        policy_delay=learn.policy_delay,
        actor_lr=learn.actor_lr,
        critic_lr=learn.critic_lr,
        loss_function=learn.loss_function,
        **greedy_settings(learn.greedy),
        actor_average=learn.actor_average or 0.0,
        actor_lr_end=learn.actor_lr_end,
        actor_lr_steps=max(1, actor_steps(cfg, env)),
    )
    return Agent(actor, critic, policy, update)


def greedy_settings(greedy: DictConfig | None) -> dict[str, Any]:
    """:class:`TD3Update`'s arguments of the greedy actor term ``learn.greedy`` (none when
    off: TD3's own actor loss)."""
    if greedy is None:
        return {}
    return dict(
        greedy_weight=greedy.weight,
        greedy_candidates=greedy.candidates,
        greedy_states=greedy.states,
        visited_greedy_weight=0.0 if greedy.noiseless is None else greedy.noiseless.weight,
    )


def td_discount(learn: DictConfig) -> float:
    """The discount of the TD target: ``learn.gamma``, shortened to ``heuristic_lambda *
    gamma`` under HuRL's horizon (``learn.geodesic.heuristic_lambda``; Cheng, Kolobov and
    Swaminathan, NeurIPS 2021), where the geodesic shaping keeps ``gamma`` and so stands in
    for the value beyond the horizon."""
    horizon = None if learn.geodesic is None else learn.geodesic.heuristic_lambda
    return learn.gamma * (1.0 if horizon is None else horizon)


def actor_steps(cfg: DictConfig, env: Any) -> int:
    """The actor steps of the whole budget: ``updates_per_step`` x frames after every batch
    past ``learn.warmup_frames``, one actor step per ``policy_delay`` updates."""
    learn = cfg.learn
    frames_per_batch = learn.num_envs * env.base_env.max_steps
    batches = -(-learn.env_steps // frames_per_batch)
    warm = min(batches, learn.warmup_frames // frames_per_batch)
    updates = (batches - warm) * round(learn.updates_per_step * frames_per_batch)
    return updates // learn.policy_delay


def make_buffer(
    cfg: DictConfig, env: Any, loss_keys: list[NestedKey], extra_keys: list[NestedKey] = ()
) -> tuple[TensorDictReplayBuffer, list[NestedKey]]:
    """The replay buffer (with ``learn.her``, TorchRL's HER buffer relabelling goal features)
    and the entries it stores of each transition: the TD3 loss's inputs, what relabelling
    reads and rewrites, and ``extra_keys``. The rest of a collected batch (truncation flags,
    step counts, trajectory ids, ...) is never read, and every stored entry costs time at
    each sample."""
    learn = cfg.learn
    storage = LazyTensorStorage(learn.buffer_size, device=cfg.device)
    if learn.her is None:
        buffer = TensorDictReplayBuffer(storage=storage, batch_size=learn.batch_size)
        return buffer, list(dict.fromkeys([*loss_keys, *extra_keys]))
    relabeler = GoalRelabeler(env)
    # Each robot's episode is one contiguous block: batches are extended robot-major.
    buffer = HERReplayBuffer(
        relabeler,
        her_ratio=learn.her.ratio,
        strategy=learn.her.strategy,
        goal_key="goal_state",
        achieved_goal_key=("next", "achieved_goal"),
        storage=storage,
        batch_size=learn.batch_size,
    )
    return buffer, list(dict.fromkeys([*loss_keys, *relabeler.keys, *extra_keys]))


def make_sampled_rewards(
    cfg: DictConfig, env: Any, n_step: NStepTransitions | None = None
) -> SampledRewards:
    """The rewards of sampled transitions kept current: the exp reward's ``reward_sigma2``
    annealed with ``learn.sigma2_decay``, and n-step sums recomputed after hindsight
    relabelling (``learn.her``)."""
    decay = cfg.learn.sigma2_decay
    return SampledRewards(
        GoalRelabeler(env).goal,
        env.base_env.max_steps,
        cfg.reward_sigma2,
        decay=1.0 if decay is None else decay.factor,
        decay_episodes=1 if decay is None else decay.episodes,
        n_step=n_step,
        relabelled=cfg.learn.her is not None,
    )


def make_geodesic(cfg: DictConfig, archive: CellArchive | None) -> GeodesicRewrites:
    """The rewrites of ``learn.geodesic`` (the reward; none when off) and of
    ``learn.critic_geodesic`` (the critic's features; none when off), both from the distance
    through the archive's graph of the env's waypoint settings (``env.waypoints``: its link
    radius and clearance costs; ``enabled`` only concerns evaluation)."""
    learn, geodesic = cfg.learn, cfg.learn.geodesic
    if geodesic is None and not learn.critic_geodesic:
        return GeodesicRewrites()
    planner = make_planner(cfg.env.waypoints, archive.goals)
    shared = GEODESIC_DISTANCE_KEY if geodesic is not None and learn.critic_geodesic else None
    features = None
    if learn.critic_geodesic:
        features = GeodesicFeatures(
            planner.distances_and_directions, scale=planner.diameter, distance_key=shared
        )
    reward = None
    if geodesic is not None:
        reward = GeodesicReward(
            planner.distances,
            geodesic.mode,
            gamma=learn.gamma,
            scale=geodesic.scale,
            distance_key=shared,
        )
    return GeodesicRewrites(features, reward)


def make_visited_states(cfg: DictConfig) -> TensorDictReplayBuffer:
    """The last ``learn.greedy.noiseless.states`` transitions of the robots without noise
    (first in, first out), ``learn.greedy.states`` of them per sample."""
    greedy = cfg.learn.greedy
    storage = LazyTensorStorage(greedy.noiseless.states, device=cfg.device)
    return TensorDictReplayBuffer(storage=storage, batch_size=greedy.states)


def make_collector(
    cfg: DictConfig, env: Any, policy: Any, archive: CellArchive | None
) -> tuple[Collector, GuidedCollectionPolicy | None]:
    """TorchRL's collector of one episode per robot per batch, every batch starting with a
    reset of all robots (the batch boundaries are then exact checkpoint points), with uniform
    random actions for the first ``learn.warmup_frames``; its policy the planner-guided one
    with ``learn.guide`` (returned too, for its checkpointed state)."""
    guide = make_guide(cfg, env, policy, archive)
    collector = Collector(
        env,
        policy if guide is None else guide,
        frames_per_batch=cfg.learn.num_envs * env.base_env.max_steps,
        total_frames=cfg.learn.env_steps,
        init_random_frames=cfg.learn.warmup_frames,
        reset_at_each_iter=True,
        auto_register_policy_transforms=False,  # the policy keeps no recurrent state
    )
    return collector, guide
