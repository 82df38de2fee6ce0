"""The learning loop: collect, store, update, evaluate, select, checkpoint."""

from __future__ import annotations

import time
from pathlib import Path

import torch
from omegaconf import DictConfig
from tensordict import TensorDictBase
from torchrl.record.loggers import Logger

from agrl.discover import GOAL_MODEL_FILE
from agrl.evaluate import EvalResult
from agrl.learn.checkpoint import Checkpointer, Progress, restore_training_state, training_state
from agrl.learn.factories import (
    load_archive,
    make_agent,
    make_buffer,
    make_collector,
    make_geodesic,
    make_sampled_rewards,
    make_train_env,
    make_visited_states,
    noiseless_robots,
)
from agrl.learn.outputs import WAYPOINT_PREFIX, LearnEvaluation, write_outputs
from agrl.learn.selection import SELECT_PREFIX, ActorSelection, final_actor_steps
from agrl.loggers import log_metrics, rewind_logger
from agrl.modules import NoiselessRobots, NStepTransitions, load_goal_model
from agrl.progress import progress_bar
from agrl.seeding import seed_torch

LOG_STREAMS = ("train", "charts", "eval", WAYPOINT_PREFIX.rstrip("/"), SELECT_PREFIX.rstrip("/"))


def mean_losses(losses: list) -> dict[str, float]:
    """Mean of each TD3 loss term over a batch's updates (actor terms on actor steps only)."""
    means = {}
    for key in ("loss_qvalue", "loss_actor", "q_value"):
        values = [loss[key] for loss in losses if key in loss]
        if values:
            means[f"train/{key}"] = float(torch.stack(values).mean())
    return means


def run_learn(cfg: DictConfig, run_dir: Path, logger: Logger | None = None) -> EvalResult:
    """Trains and evaluates the policy of ``cfg`` on ``run_dir/goal_model.pt`` (streams the
    ``train/...``, ``eval/...`` and ``charts/SPS`` metrics to ``logger``)."""
    learn = cfg.learn
    goal_model = load_goal_model(run_dir / GOAL_MODEL_FILE, device=cfg.device)
    seed_torch(cfg.seed, "learn")
    archive = load_archive(cfg, run_dir)
    env = make_train_env(cfg, goal_model, archive)
    agent = make_agent(cfg, env, goal_model)
    n_step = NStepTransitions(learn.n_step, learn.gamma) if learn.n_step > 1 else None
    sampled_rewards = make_sampled_rewards(cfg, env, n_step)
    geodesic = make_geodesic(cfg, archive)
    reward_keys = sampled_rewards.keys + geodesic.keys
    reward_keys += n_step.keys if n_step is not None else []
    loss_keys = [key for key in agent.update.loss.in_keys if key not in geodesic.written]
    buffer, stored_keys = make_buffer(cfg, env, loss_keys, reward_keys)
    noiseless = noiseless_robots(cfg)
    behaviour = NoiselessRobots(agent.policy, agent.actor, noiseless) if noiseless else agent.policy
    greedy_noiseless = learn.greedy is not None and learn.greedy.noiseless is not None
    visited = make_visited_states(cfg) if greedy_noiseless else None
    collector, guide = make_collector(cfg, env, behaviour, archive)
    evaluation = LearnEvaluation(cfg, goal_model, archive, run_dir, logger)
    selection = ActorSelection(cfg, goal_model, logger) if learn.selection else None
    checkpointer = Checkpointer(run_dir)
    progress = Progress(next_eval=learn.eval_every, next_checkpoint=learn.checkpoint_every)
    if cfg.resume and checkpointer.exists():
        state = checkpointer.load(buffer)
        progress = restore_training_state(state, agent, collector, env, guide, selection, visited)
    rewind_logger(logger, LOG_STREAMS, after=progress.frames)

    def replay_batch() -> TensorDictBase:
        """A sampled batch, its rewards made current and rewritten."""
        return geodesic(sampled_rewards.fresh(buffer.sample()))

    def visited_batch() -> TensorDictBase:
        """States the noise-free robots visited lately, with the critic's inputs there (the
        greedy term scores actions at them)."""
        return geodesic.critic_inputs(visited.sample())

    visited_sampler = visited_batch if visited is not None else None

    bar = progress_bar(
        total=learn.env_steps, initial=progress.frames, desc="learn", unit="step", mininterval=1.0
    )
    sampled_rewards.update(progress.frames)
    tic = time.perf_counter()
    for batch in collector:
        progress.frames += batch.numel()
        transitions = batch if n_step is None else n_step(batch)
        buffer.extend(transitions.select(*stored_keys).reshape(-1))
        if visited is not None:
            visited.extend(transitions[:noiseless].select(*stored_keys).reshape(-1))
        agent.policy[-1].step(batch.numel())
        train = {
            "train/reward": float(batch["next", "reward"].mean()),
            "train/goal_valid": float(
                env.base_env.is_valid_goal(batch["goal_state"][:, 0]).float().mean()
            ),
            "train/reward_sigma2": sampled_rewards.goal.sigma2,  # of this batch's episodes
        }
        sampled_rewards.update(progress.frames)  # for the next episodes and the updates below
        if progress.frames > learn.warmup_frames:
            steps = round(learn.updates_per_step * batch.numel())
            losses = [agent.update(replay_batch(), visited_sampler) for _ in range(steps)]
            progress.updates += steps
            train.update(mean_losses(losses))
        elapsed = time.perf_counter() - tic
        progress.seconds += elapsed
        sps = batch.numel() / elapsed
        log_metrics(logger, {**train, "charts/SPS": sps}, step=progress.frames)
        if progress.frames >= progress.next_eval or progress.frames >= learn.env_steps:
            results = evaluation(agent.evaluated_actor, progress, train, sps)
            progress.next_eval += learn.eval_every
            bar.set_postfix(
                {f"{name}_success": f"{r.success:.2f}" for name, r in results.items()},
                median=f"{results['direct'].final_distance_median:.1f}",
            )
        if selection is not None:
            last = progress.frames >= learn.env_steps
            selection(agent.evaluated_actor, progress.frames, last=last)
        if progress.frames >= progress.next_checkpoint:
            state = training_state(agent, collector, env, guide, selection, progress, visited)
            checkpointer.save(state, buffer, progress.frames)
            progress.next_checkpoint += learn.checkpoint_every
        bar.update(progress.frames - bar.n)
        tic = time.perf_counter()
    bar.close()
    collector.shutdown()
    if learn.selection is not None and learn.selection.final_actor_steps is not None:
        final_actor_steps(cfg, agent, replay_batch, selection, progress.frames, visited_sampler)
    return write_outputs(cfg, run_dir, logger, agent, evaluation, selection, progress)
