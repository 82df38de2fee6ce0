"""Go-Explore's exploration phase as a TorchRL collector (paper Algo. 1).

Each iteration: choose N archive cells, put the N sub-envs of a batched env in their states
(``env.reset(td, set_state=True)``: the "go" step, free in a deterministic simulator), take
``explore_steps`` random actions (repeating the previous action with some probability, as
Go-Explore does), add the states that open new cells, and yield the transitions.

Example:
    >>> from agrl.envs import DiffDriveEnv
    >>> from agrl.modules import CellArchive, CountBasedSelector, DistanceCellRule
    >>> from agrl.modules import GoExploreCollector
    >>> env = DiffDriveEnv(num_envs=64)
    >>> collector = GoExploreCollector(
    ...     env, CellArchive(DistanceCellRule(5.0)), CountBasedSelector(),
    ...     explore_steps=20, total_frames=12_800, seed=0)
    >>> for batch in collector:
    ...     pass
    >>> batch.shape, len(collector.archive) > 50
    (torch.Size([64, 20]), True)
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Iterator
from typing import Any

import numpy as np
import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule
from torchrl.collectors import BaseCollector
from torchrl.envs import EnvBase

from agrl.modules.explore.archive import CellArchive
from agrl.modules.explore.selectors import CellSelector


class GoExploreCollector(BaseCollector):
    """Collects Go-Explore transitions from a batched env and grows a cell archive.

    Args:
        env: a batched env (``batch_size=[N]``) supporting ``reset(td, set_state=True)`` with
            its restorable entries in ``state_spec`` and goal features under ``goal_key``.
        archive: the archive to grow; when empty, it starts with the env's reset state.
        selector: chooses the cells to return to (``StartOnlySelector`` = random walk).
        explore_steps: random steps after each return.
        total_frames: env-step budget (all sub-envs counted); the last iteration is shortened
            so the budget is never exceeded.
        repeat_action_prob: probability of repeating the previous action at each step.
        goal_key: where the env writes goal features.
        seed: seed of the collector's generator (selection and actions) and of the env, each
            given its own stream spawned from it.
    """

    trajs_per_batch = None
    replay_write_mode = None

    def __init__(
        self,
        env: EnvBase,
        archive: CellArchive,
        selector: CellSelector,
        *,
        explore_steps: int = 50,
        total_frames: int = 1_000_000,
        repeat_action_prob: float = 0.9,
        goal_key: str = "achieved_goal",
        seed: int | None = None,
    ) -> None:
        super().__init__()
        if len(env.batch_size) != 1:
            raise ValueError(f"GoExploreCollector needs a batched env [N], got {env.batch_size}")
        if explore_steps < 1 or total_frames < 1:
            raise ValueError(
                f"explore_steps and total_frames must be >= 1, got {explore_steps}, {total_frames}"
            )
        if not 0.0 <= repeat_action_prob < 1.0:
            raise ValueError(f"repeat_action_prob must be in [0, 1), got {repeat_action_prob}")
        if getattr(env, "max_steps", explore_steps) < explore_steps:
            raise ValueError(
                f"explore_steps={explore_steps} exceeds the env's max_steps={env.max_steps}: "
                "episodes would be truncated during exploration"
            )
        self.env = env
        self.archive = archive
        self.selector = selector
        self.explore_steps = int(explore_steps)
        self.total_frames = int(total_frames)
        self.repeat_action_prob = float(repeat_action_prob)
        self.goal_key = goal_key
        self.state_keys = list(env.state_spec.keys(True, True))
        self.frames = 0
        self.iterations = 0
        self.generator = torch.Generator(device=env.device)
        if seed is None:
            seed = int(torch.empty((), dtype=torch.int64).random_())
        self.set_seed(seed)
        if len(self.archive) == 0:
            start = env.reset()
            self.archive.add(start.select(*self.state_keys)[:1], start[self.goal_key][:1], 0)

    @property
    def num_envs(self) -> int:
        return self.env.batch_size[0]

    @property
    def requested_frames_per_batch(self) -> int:
        """Env steps of a full iteration (all sub-envs)."""
        return self.num_envs * self.explore_steps

    def __len__(self) -> int:
        """Number of iterations the budget allows (the last one may be shorter)."""
        full, rest = divmod(self.total_frames, self.requested_frames_per_batch)
        return full + int(rest >= self.num_envs)

    def _random_actions(self) -> torch.Tensor:
        spec = self.env.action_spec
        unit = torch.rand(spec.shape, generator=self.generator, device=self.env.device)
        return spec.space.low + unit * (spec.space.high - spec.space.low)

    def _explore(self, steps: int) -> TensorDictBase:
        """One Go-Explore iteration of ``steps`` steps; returns the ``[N, steps]`` transitions."""
        cells = self.selector.select(self.archive, self.num_envs, self.generator)
        self.archive.mark_chosen(cells)
        td = self.env.reset(self.archive.env_states[cells].clone(), set_state=True)
        previous = self._random_actions()

        def sticky_random_action() -> torch.Tensor:
            nonlocal previous
            shape = (self.num_envs, 1)
            repeat = torch.rand(shape, generator=self.generator, device=self.env.device)
            previous = torch.where(
                repeat < self.repeat_action_prob, previous, self._random_actions()
            )
            return previous

        batch = self.env.rollout(
            steps,
            TensorDictModule(sticky_random_action, in_keys=[], out_keys=["action"]),
            tensordict=td,
            auto_reset=False,
            break_when_any_done=False,
        )
        reached = batch.get("next").reshape(-1)  # robot-major, in visit order per robot
        found_at = self.frames + self.num_envs * (
            torch.arange(steps, device=self.env.device).repeat(self.num_envs) + 1
        )
        self.archive.add(reached.select(*self.state_keys), reached.get(self.goal_key), found_at)
        return batch

    def iterator(self) -> Iterator[TensorDictBase]:
        """Yields ``[N, explore_steps]`` transitions until the env-step budget is spent."""
        while self.frames < self.total_frames:
            steps = min(self.explore_steps, (self.total_frames - self.frames) // self.num_envs)
            if steps == 0:
                return
            batch = self._explore(steps)
            self.frames += self.num_envs * steps
            self.iterations += 1
            yield batch

    def set_seed(self, seed: int, static_seed: bool = False) -> int:
        """Seeds the collector's generator (selection, actions) and the env with two
        independent streams spawned from ``seed`` (one seed for both would correlate them)."""
        collector_seed, env_seed = np.random.SeedSequence(seed).generate_state(2, np.uint64) >> 1
        self.generator.manual_seed(int(collector_seed))
        return self.env.set_seed(int(env_seed), static_seed=static_seed)

    def state_dict(self) -> OrderedDict:
        """Counters, generator and archive: enough to resume the exploration exactly."""
        return OrderedDict(
            frames=self.frames,
            iterations=self.iterations,
            generator=self.generator.get_state(),
            archive=self.archive.state_dict(),
        )

    def load_state_dict(self, state_dict: OrderedDict) -> None:
        self.frames = int(state_dict["frames"])
        self.iterations = int(state_dict["iterations"])
        self.generator.set_state(state_dict["generator"])
        self.archive.load_state_dict(state_dict["archive"])

    def shutdown(self, timeout: float | None = None, close_env: bool = True) -> None:
        """Closes the env (when ``close_env``); the archive stays usable."""
        if close_env and not self.env.is_closed:
            self.env.close()

    def update_policy_weights_(self, *args: Any, **kwargs: Any) -> None:
        """Go-Explore acts randomly: there is no policy to update."""
