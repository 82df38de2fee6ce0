"""A collector's policy whose first robots act as the evaluated policy does."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase


class NoiselessRobots(TensorDictModuleBase):
    """The exploring policy, except that the first ``count`` robots of the batch act with the
    bare actor, without exploration noise.

    Evaluation runs the deterministic actor, and a deterministic actor that pushes into an
    obstacle stays there: the pose does not change, so neither does the action. Exploration
    noise shakes the training robots free of such places, so they are rare in the replay
    buffer, and the actor is never corrected where the evaluated policy gets stuck. Episodes
    of robots without noise (from the start pose, with
    :meth:`~agrl.envs.DiffDriveEnv.set_start_states`' ``pinned``) put those states into the
    buffer, for the critic and the actor to learn from. Not in the paper.

    Args:
        policy: the exploring policy (the actor followed by its noise; writes ``"action"``).
        actor: the bare actor, for the first ``count`` robots.
        count: how many robots act without noise (0: ``policy`` alone).

    Raises:
        ValueError: a negative ``count``.

    Example:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import Bounded
        >>> from agrl.modules import make_exploration_policy, make_td3_actor_critic
        >>> spec = Bounded(-1.0, 1.0, shape=(2,))
        >>> actor, _ = make_td3_actor_critic(4, 2, spec)
        >>> policy = NoiselessRobots(make_exploration_policy(actor, spec, 0.3), actor, 2)
        >>> td = TensorDict(observation=torch.randn(8, 4), goal=torch.randn(8, 2), batch_size=[8])
        >>> actions = policy(td.clone())["action"]
        >>> torch.allclose(actions[:2], actor(td.clone())["action"][:2])
        True
    """

    def __init__(
        self, policy: TensorDictModuleBase, actor: TensorDictModuleBase, count: int
    ) -> None:
        if count < 0:
            raise ValueError(f"count must be >= 0, got {count!r}")
        super().__init__()
        self.policy = policy
        self.actor = actor
        self.count = int(count)
        self.in_keys = list(policy.in_keys)
        self.out_keys = list(policy.out_keys)

    @torch.no_grad()
    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        if not self.count:
            return self.policy(tensordict)
        noiseless = self.actor(tensordict[: self.count].select(*self.actor.in_keys))
        tensordict = self.policy(tensordict)
        action = tensordict.get("action").clone()
        action[: self.count] = noiseless.get("action")
        return tensordict.set("action", action)
