"""TD3 updates per second: agrl's TorchRL update vs a bare-PyTorch TD3 on the same networks.

Three updaters run on the same networks (actor 64-64 tanh, twin critics 256-256, ReLU;
observation 4 + goal 2, action 2), optimiser (fused Adam) and replay batch:

- ``TD3Update``: :class:`agrl.modules.TD3Update` (TorchRL's TD3Loss + SoftUpdate);
- ``naive TD3Loss``: the straightforward TorchRL loop (``loss(batch)`` every call, one
  backward of both losses per optimiser, vmapped critics), for reference;
- ``bare PyTorch``: Fujimoto's TD3 update written out by hand, the baseline.

The critic steps alone (``TD3Update.critic_step``, i.e. ``TD3Loss.value_loss`` + backward +
Adam, and bare PyTorch's) are timed in the same repetitions. They bound what any update
built on ``TD3Loss.value_loss`` can reach: bare's time plus the extra time of that critic
step, against bare's time. At batch 2 the arithmetic is negligible, so the rates there are
each updater's fixed per-call cost.

Repetitions of each are interleaved (the order rotates) so load from other processes
hits all three alike; the rates are medians over repetitions and the ratio range is over
repetitions. The batch holds everything a collector + GoalTransform replay sample holds.

Usage: ``python bench/td3_updates.py [--batch-sizes 2 256 1024] [--reps 7] [--threads 1]``
"""

from __future__ import annotations

import argparse
import copy
import statistics
import time
from collections.abc import Callable

import torch
import torch.nn.functional as F
from tensordict import TensorDict
from torch import nn
from torchrl.data import Bounded
from torchrl.objectives import SoftUpdate, TD3Loss

from agrl.modules import TD3Update, make_td3_actor_critic

OBS_DIM, GOAL_DIM, ACTION_DIM = 4, 2, 2
GAMMA, TAU, POLICY_NOISE, NOISE_CLIP, POLICY_DELAY, LR = 0.99, 0.005, 0.2, 0.5, 2, 1e-3
CRITIC_STEP, BARE_CRITIC_STEP = "TD3Update.critic_step", "BareTD3.critic_step"


def replay_batch(n: int, device: torch.device) -> TensorDict:
    """A replay sample with the entries a collector + GoalTransform store."""

    def step() -> dict[str, torch.Tensor]:
        return {
            "observation": torch.randn(n, OBS_DIM),
            "goal": torch.randn(n, GOAL_DIM),
            "goal_state": torch.randn(n, GOAL_DIM),
            "achieved_goal": torch.randn(n, GOAL_DIM),
            "done": torch.zeros(n, 1, dtype=torch.bool),
            "terminated": torch.zeros(n, 1, dtype=torch.bool),
            "truncated": torch.zeros(n, 1, dtype=torch.bool),
            "step_count": torch.zeros(n, 1, dtype=torch.int64),
        }

    return TensorDict(
        {
            **step(),
            "action": torch.rand(n, ACTION_DIM) * 2 - 1,
            "collector": {"traj_ids": torch.zeros(n, dtype=torch.int64)},
            "next": {**step(), "reward": torch.randn(n, 1)},
        },
        batch_size=[n],
    ).to(device)


class BareTD3:
    """Fujimoto's TD3 update (author's reference code) on plain modules and tensors."""

    def __init__(self, actor: nn.Module, critic: nn.Module) -> None:
        self.actor = actor
        self.critics = nn.ModuleList([critic, copy.deepcopy(critic)])
        self.actor_target = copy.deepcopy(actor).requires_grad_(False)
        self.critics_target = copy.deepcopy(self.critics).requires_grad_(False)
        self.actor_optimizer = torch.optim.Adam(actor.parameters(), lr=LR, fused=True)
        self.critic_optimizer = torch.optim.Adam(self.critics.parameters(), lr=LR, fused=True)
        self.num_updates = 0

    def __call__(self, batch: TensorDict) -> None:
        self.num_updates += 1
        self.critic_step(batch)
        if self.num_updates % POLICY_DELAY == 0:
            obs, goal = batch["observation"], batch["goal"]
            actor_loss = -self.critics[0](obs, goal, self.actor(obs, goal)).mean()
            self.actor_optimizer.zero_grad(set_to_none=True)
            actor_loss.backward()
            self.actor_optimizer.step()
            for net, target_net in (
                (self.critics, self.critics_target),
                (self.actor, self.actor_target),
            ):
                torch._foreach_lerp_(list(target_net.parameters()), list(net.parameters()), TAU)

    def critic_step(self, batch: TensorDict) -> None:
        """The twin critics' step: smoothed target, both regressions, one Adam step."""
        obs, goal, action = batch["observation"], batch["goal"], batch["action"]
        next_obs, next_goal = batch["next", "observation"], batch["next", "goal"]
        not_done = (~batch["next", "terminated"]).float()
        with torch.no_grad():
            noise = (torch.randn_like(action) * POLICY_NOISE).clamp(-NOISE_CLIP, NOISE_CLIP)
            next_action = (self.actor_target(next_obs, next_goal) + noise).clamp(-1, 1)
            q1, q2 = (q(next_obs, next_goal, next_action) for q in self.critics_target)
            target = batch["next", "reward"] + not_done * GAMMA * torch.min(q1, q2)
        loss = sum(F.mse_loss(q(obs, goal, action), target) for q in self.critics)
        self.critic_optimizer.zero_grad(set_to_none=True)
        loss.backward()
        self.critic_optimizer.step()


class NaiveTD3Loss:
    """The plain TorchRL loop: ``loss(batch)`` (both losses) on every call."""

    def __init__(self, actor: nn.Module, critic: nn.Module, spec: Bounded) -> None:
        self.loss = TD3Loss(actor, critic, action_spec=spec, loss_function="l2")
        self.loss.make_value_estimator(gamma=GAMMA)
        self.target_update = SoftUpdate(self.loss, tau=TAU)
        params = self.loss.qvalue_network_params.values(True, True)
        self.critic_optimizer = torch.optim.Adam(params, lr=LR, fused=True)
        params = self.loss.actor_network_params.values(True, True)
        self.actor_optimizer = torch.optim.Adam(params, lr=LR, fused=True)
        self.num_updates = 0

    def __call__(self, batch: TensorDict) -> None:
        self.num_updates += 1
        losses = self.loss(batch)
        update_actor = self.num_updates % POLICY_DELAY == 0
        loss = losses["loss_qvalue"] + (losses["loss_actor"] if update_actor else 0)
        loss.backward()
        self.critic_optimizer.step()
        self.critic_optimizer.zero_grad(set_to_none=True)
        if update_actor:
            self.actor_optimizer.step()
            self.target_update.step()
        self.actor_optimizer.zero_grad(set_to_none=True)


def rates(
    updaters: dict[str, Callable[[TensorDict], object]],
    batch: TensorDict,
    reps: int,
    updates: int,
    sync: Callable[[], None],
) -> dict[str, list[float]]:
    """Updates/s of each updater per repetition, repetitions interleaved."""
    names = list(updaters)
    for update in updaters.values():
        for _ in range(max(4, updates // 5)):
            update(batch)
    out: dict[str, list[float]] = {name: [] for name in names}
    for rep in range(reps):
        for name in names[rep % len(names) :] + names[: rep % len(names)]:
            sync()
            start = time.perf_counter()
            for _ in range(updates):
                updaters[name](batch)
            sync()
            out[name].append(updates / (time.perf_counter() - start))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch-sizes", type=int, nargs="+", default=[2, 256, 1024])
    parser.add_argument("--reps", type=int, default=7)
    parser.add_argument("--seconds-per-rep", type=float, default=0.5)
    parser.add_argument(
        "--threads", type=int, default=1, help="torch threads (the CPU is shared: 1 is stabler)"
    )
    parser.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    args = parser.parse_args()
    torch.manual_seed(0)
    torch.set_num_threads(args.threads)
    device = torch.device(args.device)
    sync = torch.cuda.synchronize if device.type == "cuda" else lambda: None
    spec = Bounded(-1.0, 1.0, shape=(ACTION_DIM,), device=device)
    print(
        f"device {device}, {args.threads} thread(s), actor 64-64, critics 256-256, "
        f"obs {OBS_DIM} + goal {GOAL_DIM}, action {ACTION_DIM}, policy delay {POLICY_DELAY}"
    )
    for batch_size in args.batch_sizes:
        actor, critic = make_td3_actor_critic(OBS_DIM, GOAL_DIM, spec, device=device)
        update = TD3Update(actor, critic, spec, gamma=GAMMA, tau=TAU, actor_lr=LR)
        bare_update = BareTD3(copy.deepcopy(actor.module), copy.deepcopy(critic.module))
        updaters = {
            "TD3Update": update,
            "naive TD3Loss": NaiveTD3Loss(copy.deepcopy(actor), copy.deepcopy(critic), spec),
            "bare PyTorch": bare_update,
            CRITIC_STEP: update.critic_step,
            BARE_CRITIC_STEP: bare_update.critic_step,
        }
        batch = replay_batch(batch_size, device)
        # Size each repetition from a quick probe of the slowest updater.
        probe = rates(updaters, batch, reps=1, updates=5, sync=sync)
        updates = max(5, int(args.seconds_per_rep * min(min(r) for r in probe.values())))
        result = rates(updaters, batch, args.reps, updates, sync)
        critic_step, bare_critic_step = result.pop(CRITIC_STEP), result.pop(BARE_CRITIC_STEP)
        bare = result["bare PyTorch"]
        print(f"batch {batch_size} ({args.reps} x {updates} updates each):")
        for name, values in result.items():
            print(
                f"  {name:14s} {statistics.median(values):7.1f} updates/s   "
                f"ratio to bare {ratio_range([v / b for v, b in zip(values, bare)])}"
            )
        # An update whose critic step is TD3Loss's, doing everything else as fast as bare
        # PyTorch does it, spends bare's time plus the difference of the two critic steps.
        bound = [
            (1 / b) / (1 / b + 1 / ours - 1 / base)
            for b, ours, base in zip(bare, critic_step, bare_critic_step)
        ]
        print(
            f"  critic step alone: TD3Loss.value_loss {1e3 / statistics.median(critic_step):.2f} "
            f"ms, bare {1e3 / statistics.median(bare_critic_step):.2f} ms; so any update on "
            f"TD3Loss.value_loss reaches at most {ratio_range(bound)} of bare"
        )


def ratio_range(ratios: list[float]) -> str:
    """Median and range over repetitions."""
    return f"{statistics.median(ratios):.2f} (reps {min(ratios):.2f}-{max(ratios):.2f})"


if __name__ == "__main__":
    main()
