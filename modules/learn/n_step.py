"""Multi-step returns that stay exact when goals are relabelled or rewards recomputed.

An n-step TD target, ``sum_{j<k} gamma^j r_{t+j} + gamma^k Q(s_{t+k}, ...)``, carries a reward
k steps back per update instead of one: on a 200-step episode, the value of reaching a
goal travels back to the start in a few dozen updates rather than hundreds.

TorchRL's ``MultiStepTransform`` sums the rewards when transitions enter the replay buffer.
A goal-conditioned learner cannot use those sums: hindsight relabelling gives a sampled
transition another goal, and an annealed or geodesic reward is recomputed at sampling
time. :class:`NStepTransitions` therefore stores, with each transition, its n-step reward
(the collected rewards summed) and the achieved goals of the ``n`` steps ahead
(``window_key``), from which a sampled transition's reward is recomputed for the goal it
has then (:func:`window_return`). Its ``"next"`` entries are those of step ``t + k - 1``
(``k = n``, or fewer where the episode ends first), and ``"steps_to_next_obs"`` is ``k``:
TorchRL's TD(0) estimator (that of ``TD3Loss``) then discounts the bootstrap by ``gamma^k``,
and does not bootstrap where ``"terminated"`` (step ``t + k - 1``'s) is set. The flags that
delimit episodes, ``"done"`` and ``"truncated"``, stay those of step ``t``: hindsight
relabelling finds each transition's episode by them.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey

WINDOW_KEY = ("next", "achieved_goal_window")
STEPS_KEY = "steps_to_next_obs"  # the key TorchRL's value estimators read


def window_return(step_rewards: torch.Tensor, steps: torch.Tensor, gamma: float) -> torch.Tensor:
    """``sum_{j < k} gamma^j r_j`` of each transition's ``k = steps`` first step rewards.

    Args:
        step_rewards: ``[..., n, 1]`` the rewards of the steps ahead (those past ``k`` ignored).
        steps: ``[..., 1]`` how many of them count.
        gamma: the discount.

    Returns:
        ``[..., 1]``.
    """
    n = step_rewards.shape[-2]
    ahead = torch.arange(n, device=step_rewards.device)
    weights = (gamma**ahead).to(step_rewards.dtype) * (ahead < steps).to(step_rewards.dtype)
    return (weights.unsqueeze(-1) * step_rewards).sum(-2)


class NStepTransitions:
    """Turns whole episodes ``[robots, T]`` into n-step transitions for a replay buffer.

    Args:
        n: steps per transition (1 leaves the transitions one-step but still stores the
            window and ``"steps_to_next_obs"``).
        gamma: the discount of the summed rewards (the learner's).
        achieved_goal_key: the goal features after a step, under ``"next"``.
        done_key: under ``"next"``; a window never crosses the end of an episode.
        boundary_keys: under ``"next"``, the flags kept from step ``t`` (episode ends).
        window_key: where the ``[n, goal_dim]`` achieved goals of the steps ahead go (padded
            with the last one past the episode's end).
        reward_key: under ``"next"``: each step's reward, replaced by the n-step reward.

    Raises:
        ValueError: ``n`` not a positive int, ``gamma`` outside [0, 1].

    Example:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from agrl.modules import NStepTransitions
        >>> position = torch.arange(1.0, 5.0).view(1, 4, 1)  # one robot, 4 steps, 1-D
        >>> done = torch.tensor([False, False, False, True]).view(1, 4, 1)
        >>> reward = torch.ones(1, 4, 1)
        >>> episode = TensorDict(
        ...     {"next": {"achieved_goal": position, "done": done, "reward": reward}},
        ...     batch_size=[1, 4],
        ... )
        >>> out = NStepTransitions(3, gamma=0.5)(episode)
        >>> out["steps_to_next_obs"].flatten().tolist()  # the last windows end with the episode
        [3, 3, 2, 1]
        >>> out["next", "achieved_goal"].flatten().tolist()  # s_{t+k}
        [3.0, 4.0, 4.0, 4.0]
        >>> out["next", "reward"].flatten().tolist()  # 1 + 0.5 + 0.25, ...
        [1.75, 1.75, 1.5, 1.0]
        >>> out["next", "achieved_goal_window"][0, 0].flatten().tolist()
        [1.0, 2.0, 3.0]
    """

    def __init__(
        self,
        n: int,
        gamma: float,
        *,
        achieved_goal_key: NestedKey = "achieved_goal",
        done_key: NestedKey = "done",
        window_key: NestedKey = WINDOW_KEY,
        reward_key: NestedKey = "reward",
        boundary_keys: tuple[NestedKey, ...] = ("done", "truncated"),
    ) -> None:
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise ValueError(f"n must be an int >= 1, got {n!r}")
        if not 0 <= gamma <= 1:
            raise ValueError(f"gamma must be in [0, 1], got {gamma!r}")
        self.n = n
        self.gamma = float(gamma)
        self.achieved_goal_key = ("next", achieved_goal_key)
        self.done_key = ("next", done_key)
        self.window_key = window_key
        self.reward_key = ("next", reward_key)
        self.boundary_keys = [("next", key) for key in boundary_keys]

    @property
    def keys(self) -> list[NestedKey]:
        """What a replay buffer must store of each transition besides the learner's inputs."""
        return [self.window_key, STEPS_KEY]

    @torch.no_grad()
    def __call__(self, episodes: TensorDictBase) -> TensorDictBase:
        """The n-step transitions ``[robots, T]`` of ``episodes`` (time the last dimension)."""
        if episodes.ndim != 2:
            raise ValueError(f"episodes must be [robots, T], got {tuple(episodes.batch_size)}")
        robots, horizon = episodes.batch_size
        done = episodes.get(self.done_key).reshape(robots, horizon)
        time = torch.arange(horizon, device=done.device).expand(robots, horizon)
        # The last step of the episode each step is in (the batch's last step at the latest).
        ends = torch.where(done, time, torch.full_like(time, horizon - 1))
        episode_end = ends.flip(-1).cummin(-1).values.flip(-1)
        last = torch.minimum(time + self.n - 1, episode_end)
        offsets = torch.arange(self.n, device=done.device)
        ahead = torch.minimum(time.unsqueeze(-1) + offsets, last.unsqueeze(-1))  # [R, T, n]
        rows = torch.arange(robots, device=done.device).view(robots, 1, 1)
        steps = (last - time + 1).unsqueeze(-1)
        rewards = episodes.get(self.reward_key)[rows, ahead]
        out = episodes.clone(False)
        out.set("next", episodes.get("next").gather(-1, last))
        for key in self.boundary_keys:
            if key in episodes.keys(include_nested=True):
                out.set(key, episodes.get(key))
        out.set(self.reward_key, window_return(rewards, steps, self.gamma))
        out.set(self.window_key, episodes.get(self.achieved_goal_key)[rows, ahead])
        out.set(STEPS_KEY, steps)
        return out
