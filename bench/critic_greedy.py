"""Is the critic or the actor what misses the targets? A probe of a run's last checkpoint.

TD3's actor climbs its critic by the policy gradient; where the actor fails, either the critic
does not know the way or the actor does not follow it. This probe rolls out, on the run's
held-out targets (``learn.eval_targets`` of ``learn.eval_seed``) from the fixed start:

- the actor, as the run's evaluation does (the paper's protocol: the target's code alone);
- "critic-greedy": the controller that takes at every step the action of a ``--grid`` x
  ``--grid`` grid over the action box that the first critic rates highest, given the critic's
  own inputs (with ``learn.critic_geodesic``, the distance through explored space: this is a
  probe of what the critic knows, not a policy of the paper's protocol).

It prints each one's success, median final distance and how many of its failures end still
(moved less than one unit in the last 20 steps), and how many replayed transitions of the
checkpoint's buffer lie within ``--radius`` of where the actor's failures end (the median
over them) and of the start pose: where the training data is thin, the actor is corrected
little. It draws the failing robots of both, with their headings, in
``RUN_DIR/critic_greedy.png``.

Usage: ``python bench/critic_greedy.py RUN_DIR [--grid 21] [--radius 10]`` on the directory
of an ``agrl run`` that wrote checkpoints (``learn.checkpoint_every``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import torch  # noqa: E402
from omegaconf import OmegaConf  # noqa: E402
from tensordict import TensorDict  # noqa: E402

import agrl.conf  # noqa: E402
from agrl.evaluate import Evaluator  # noqa: E402
from agrl.learn import (  # noqa: E402
    Checkpointer,
    load_archive,
    make_agent,
    make_buffer,
    make_geodesic,
    make_sampled_rewards,
    make_train_env,
)
from agrl.modules.goals.io import load_goal_model  # noqa: E402

STILL_STEPS = 20  # a failure "ends still" when it moved less than one unit in these steps


def critic_greedy_controller(agent, features, grid: torch.Tensor):
    """The controller that acts by the first critic's best action of ``grid`` ``[K, 2]``."""
    critic = agent.critic
    params = agent.update.loss.qvalue_network_params[0]
    inputs = [key for key in critic.in_keys if key != "action"]

    def act(td: TensorDict) -> TensorDict:
        if features is not None:
            features.states_only(td)
        n, k = td.batch_size[0], len(grid)
        scored = td.select(*inputs).unsqueeze(1).expand(n, k).reshape(-1).clone()
        scored["action"] = grid.repeat(n, 1)
        with params.to_module(critic):
            value = critic(scored)["state_action_value"].view(n, k)
        td["action"] = grid[value.argmax(1)]
        return td

    return act


def report(name: str, evaluator: Evaluator, policy) -> tuple[torch.Tensor, torch.Tensor]:
    """Prints a policy's result; returns its positions ``[n, T, 2]`` and headings ``[n]``."""
    result, rollout = evaluator(policy, 0)
    xy = rollout["next", "achieved_goal"]
    final = (xy[:, -1] - evaluator.targets).norm(dim=-1)
    failed = final > evaluator.threshold
    still = (xy[:, -1] - xy[:, -1 - STILL_STEPS]).norm(dim=-1) < 1.0
    print(
        f"{name:>13}: success {100 * result.success:5.1f} %, median final distance "
        f"{result.final_distance_median:6.1f}; {int(failed.sum())} failures, "
        f"{int((failed & still).sum())} of them still"
    )
    return xy, rollout["next", "state"][:, -1, 2]


def load_checkpoint(run: Path):
    """The run's config, goal model, archive, agent and replay buffer at its last checkpoint
    (exits with a message when it has none)."""
    if not Checkpointer(run).exists():
        sys.exit(f"{run}: no checkpoint (train with learn.checkpoint_every)")
    cfg = OmegaConf.load(run / "config.yaml")
    # A run written before a learn setting existed has none: it trained with its default.
    defaults = OmegaConf.load(Path(agrl.conf.__file__).parent / "learn" / "td3.yaml")
    defaults.pop("defaults")
    cfg.learn = OmegaConf.merge(defaults, cfg.learn)
    goal_model = load_goal_model(run / "goal_model.pt", device=cfg.device)
    archive = load_archive(cfg, run)
    env = make_train_env(cfg, goal_model, archive)
    agent = make_agent(cfg, env, goal_model)
    geodesic = make_geodesic(cfg, archive)
    loss_keys = [key for key in agent.update.loss.in_keys if key not in geodesic.written]
    reward_keys = make_sampled_rewards(cfg, env).keys + geodesic.keys
    buffer, _ = make_buffer(cfg, env, loss_keys, reward_keys)
    state = Checkpointer(run).load(buffer)
    agent.update.load_state_dict(state["update"])
    print(f"{run}: checkpoint at {state['progress']['frames']} env steps")
    return cfg, goal_model, archive, env, agent, buffer


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--grid", type=int, default=21, help="actions per axis of the grid")
    parser.add_argument("--radius", type=float, default=10.0, help="of the replay counts")
    args = parser.parse_args(argv)
    run = args.run_dir
    torch.set_num_threads(1)
    cfg, goal_model, archive, env, agent, buffer = load_checkpoint(run)
    axis = torch.linspace(-1.0, 1.0, args.grid)
    features = make_geodesic(cfg, archive).features
    evaluator = Evaluator(cfg, goal_model, waypoints=False)
    controllers = {
        "actor": agent.actor,
        "critic-greedy": critic_greedy_controller(
            agent, features, torch.cartesian_prod(axis, axis)
        ),
    }
    fig, axes = plt.subplots(1, 2, figsize=(12, 6))
    with torch.no_grad():
        for ax, (name, policy) in zip(axes, controllers.items()):
            xy, heading = report(name, evaluator, policy)
            final = (xy[:, -1] - evaluator.targets).norm(dim=-1)
            failed = torch.nonzero(final > evaluator.threshold).flatten()
            evaluator.base_env.plot_background(ax)
            for i in failed[:60].tolist():
                ax.plot(xy[i, :, 0], xy[i, :, 1], lw=0.5)
                x, y = xy[i, -1].tolist()
                ax.arrow(
                    x,
                    y,
                    12 * heading[i].cos().item(),
                    12 * heading[i].sin().item(),
                    width=0.8,
                    color="r",
                )
            ax.scatter(*evaluator.targets[failed].T, marker="x", s=10, c="b")
            ax.set_title(f"{name}: {len(failed)} failures (first 60 drawn), their targets x")
            if name == "actor":
                replayed = buffer.storage[: len(buffer)]["next", "achieved_goal"]
                start = torch.as_tensor(env.base_env.grid.start[:2], dtype=replayed.dtype)
                near = torch.cdist(torch.cat((xy[failed, -1], start[None])), replayed)
                counts = (near <= args.radius).sum(1)
                print(
                    f"replayed transitions within {args.radius:g} of where the actor's failures "
                    f"end: median {int(counts[:-1].median()) if len(failed) else 0}; of the "
                    f"start pose: {int(counts[-1])}; of {len(replayed)}"
                )
    fig.tight_layout()
    fig.savefig(run / "critic_greedy.png", dpi=80)
    print(f"figure: {run / 'critic_greedy.png'}")


if __name__ == "__main__":
    main()
