"""Does the actor swing without a moving critic? More actor steps on a checkpoint's frozen
critics.

Between two validations of a training run, the actor's success can move by 20-30 points.
Either the actor follows a critic that keeps changing, or the actor's own steps move it that
far. This probe loads a run's last checkpoint (networks, optimiser moments and replay buffer),
freezes the critics and takes ``--steps`` more actor steps, each the run's own actor loss
(TD3's, with the greedy term of ``learn.greedy_actor_weight``) on a replay batch prepared as
in training (relabelled, rewards made current and rewritten), at the actor's rate or
``--lr``. Every ``--every`` steps it prints the actor's success on the run's validation
targets (``learn.select_seed``) and on its held-out targets (``learn.eval_seed``).

Usage: ``python bench/frozen_critic.py RUN_DIR [--steps 4000] [--every 1000] [--lr LR]`` on
the directory of an ``agrl run`` that wrote checkpoints (``learn.checkpoint_every``).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import torch
from critic_greedy import load_checkpoint

from agrl.evaluate import Evaluator
from agrl.learn import ActorSelection, SampledRewards, make_geodesic


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--steps", type=int, default=4000, help="actor steps")
    parser.add_argument("--every", type=int, default=1000, help="actor steps between reports")
    parser.add_argument("--lr", type=float, default=None, help="the actor's rate (the run's)")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    cfg, goal_model, archive, env, agent, buffer = load_checkpoint(args.run_dir)
    update = agent.update
    if args.lr is not None:
        for group in update.actor_optimizer.param_groups:
            group["lr"] = args.lr
    sampled_rewards = SampledRewards(cfg, env)
    rewrites = [m for m in make_geodesic(cfg, archive) if m is not None]
    validation = ActorSelection(cfg, goal_model, None).evaluator
    held_out = Evaluator(cfg, goal_model, waypoints=False)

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
        sample = sampled_rewards.fresh(buffer.sample())
        for rewrite in rewrites:
            sample = rewrite(sample)
        update.actor_loss(sample).backward()
        update.actor_optimizer.step()
        update.actor_optimizer.zero_grad(set_to_none=True)
        if step % args.every == 0:
            report(step, time.perf_counter() - tic)


if __name__ == "__main__":
    main()
