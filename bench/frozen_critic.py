"""Does the actor swing without a moving critic? More actor steps on a checkpoint's frozen
critics.

Between two validations of a training run, the actor's success can move by 20-30 points.
Either the actor follows a critic that keeps changing, or the actor's own steps move it that
far. This probe loads a run's last checkpoint (networks, optimiser moments and replay buffer),
freezes the critics and takes ``--steps`` more actor steps, each the run's own actor loss
(TD3's, with the greedy term of ``learn.greedy``) on a replay batch prepared as
in training (relabelled, rewards made current and rewritten), at the actor's rate or
``--lr``. Every ``--every`` steps it prints the actor's success on the run's validation
targets (``learn.selection.seed``) and on its held-out targets (``learn.eval_seed``).

With ``--visited-weight W``, the actor loss also has the greedy term, W times, on states the
bare actor visits from the start pose: every ``--collect-every`` actor steps all training
robots run one episode from there without noise toward training goals, and the latest
``--pool`` of their transitions are kept (what ``learn.greedy.noiseless`` does
with the noiseless robots of a run).

Usage: ``python bench/frozen_critic.py RUN_DIR [--steps 4000] [--every 1000] [--lr LR]
[--visited-weight 10 --collect-every 250 --pool 40000]`` on the directory of an ``agrl
run`` that wrote checkpoints (``learn.checkpoint_every``).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import torch
from critic_greedy import load_checkpoint
from torchrl.envs.utils import ExplorationType, set_exploration_type

from agrl.evaluate import Evaluator
from agrl.learn import (
    ActorSelection,
    make_geodesic,
    make_sampled_rewards,
    make_train_env,
    make_visited_states,
)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--steps", type=int, default=4000, help="actor steps")
    parser.add_argument("--every", type=int, default=1000, help="actor steps between reports")
    parser.add_argument("--lr", type=float, default=None, help="the actor's rate (the run's)")
    parser.add_argument("--visited-weight", type=float, default=0.0, help="greedy term's")
    parser.add_argument("--collect-every", type=int, default=250, help="actor steps")
    parser.add_argument("--pool", type=int, default=40000, help="visited transitions kept")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    cfg, goal_model, archive, env, agent, buffer = load_checkpoint(args.run_dir)
    update = agent.update
    if args.lr is not None:
        for group in update.actor_optimizer.param_groups:
            group["lr"] = args.lr
    sampled_rewards = make_sampled_rewards(cfg, env)
    geodesic = make_geodesic(cfg, archive)
    validation = ActorSelection(cfg, goal_model, None).evaluator
    held_out = Evaluator(cfg, goal_model, waypoints=False)
    update.visited_greedy_weight = args.visited_weight
    visited = None
    if args.visited_weight:
        cfg.learn.noiseless = {"fraction": 1.0}  # every robot from the start pose
        greedy = cfg.learn.greedy or {"weight": 0.0, "candidates": 32, "states": 256}
        cfg.learn.greedy = {
            **greedy,
            "noiseless": {"weight": args.visited_weight, "states": args.pool},
        }
        pinned_env = make_train_env(cfg, goal_model, archive)
        visited = make_visited_states(cfg)

    def collect() -> None:
        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
            episodes = pinned_env.rollout(
                pinned_env.base_env.max_steps, agent.actor, break_when_any_done=False
            )
        visited.extend(episodes.reshape(-1))

    def visited_batch():
        return geodesic.critic_inputs(visited.sample())

    def report(steps: int, seconds: float) -> None:
        with torch.no_grad():
            val, _ = validation(agent.actor, 0)
            test, _ = held_out(agent.actor, 0)
        print(
            f"{steps:6d} actor steps ({seconds:4.0f} s): validation {100 * val.success:5.1f} %, "
            f"held-out {100 * test.success:5.1f} % (median {test.final_distance_median:.1f})",
            flush=True,
        )

    report(0, 0.0)
    tic = time.perf_counter()
    for step in range(1, args.steps + 1):
        if visited is not None and step % args.collect_every == 1 % args.collect_every:
            collect()
        sample = geodesic(sampled_rewards.fresh(buffer.sample()))
        update.actor_step(sample, None if visited is None else visited_batch())
        if step % args.every == 0:
            report(step, time.perf_counter() - tic)


if __name__ == "__main__":
    main()
