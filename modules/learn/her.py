"""Hindsight relabelling for the goal-conditioned envs of agrl, on TorchRL's HERReplayBuffer.

``HERReplayBuffer`` swaps a sampled transition's goal for a goal features vector achieved
later in its episode and asks a reward function for the new reward. In agrl the policy sees
several inputs derived from the goal (the code ``"goal"``, its standardised ``"policy_goal"``
and, on the robot, the goal in the robot frame inside ``"observation"``), so the reward
function here re-derives all of them from the swapped goal before computing the reward
with the goal transform's own :meth:`~agrl.modules.GoalTransform.compute_reward`. The goal
features are first encoded and decoded (``decode(encode(s))``), as the env would have
produced them had it drawn that code.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.envs import ObservationNorm, TransformedEnv

from agrl.modules.learn.goal_transform import GoalTransform
from agrl.modules.learn.robot_frame_goal import RobotFrameGoal


class GoalRelabeler:
    """The ``reward_fn`` of a ``HERReplayBuffer(goal_key="goal_state", ...)`` over ``env``.

    Args:
        env: the training env: its transforms hold the goal transform, the policy-goal
            standardisation and (optionally) the robot-frame goal.
    """

    def __init__(self, env: TransformedEnv) -> None:
        transforms = list(env.transform)
        self.goal = next(t for t in transforms if isinstance(t, GoalTransform))
        self.policy_goal = next(t for t in transforms if isinstance(t, ObservationNorm))
        self.robot_frame = next((t for t in transforms if isinstance(t, RobotFrameGoal)), None)

    @property
    def keys(self) -> list[NestedKey]:
        """The entries of a transition that relabelling reads or rewrites."""
        keys = ["goal", "goal_state", self.policy_goal.out_keys[0]]
        if self.robot_frame is not None:
            keys += ["observation", self.robot_frame.pose_key]
        return [*keys, *(("next", key) for key in keys), ("next", "achieved_goal")]

    @torch.no_grad()
    def write_goal(
        self, td: TensorDictBase, goal_state: torch.Tensor, prefixes: tuple = ((), ("next",))
    ) -> torch.Tensor:
        """Writes, in place under each of ``prefixes``, the goal inputs of ``goal_state`` (goal
        features): the code ``decode``-able back from it, its decoded mean, the standardised
        policy goal and the robot-frame goal in the observation. Returns the code."""
        model = self.goal.goal_model
        code = model.encode(goal_state)
        decoded, _ = model.decode(code)
        policy_goal = self.policy_goal._apply_transform(code)
        for prefix in prefixes:
            td.set_((*prefix, "goal"), code)
            td.set_((*prefix, "goal_state"), decoded)
            td.set_((*prefix, self.policy_goal.out_keys[0]), policy_goal)
            if self.robot_frame is not None:
                observation = td.get((*prefix, "observation")).clone()
                pose = td.get((*prefix, self.robot_frame.pose_key))
                relative = self.robot_frame.relative_goal(pose, decoded)
                observation[..., -relative.shape[-1] :] = relative
                td.set_((*prefix, "observation"), observation)
        return code

    @torch.no_grad()
    def __call__(self, batch: TensorDictBase) -> torch.Tensor:
        code = self.write_goal(batch, batch.get("goal_state"))
        return self.goal.compute_reward(batch.get(("next", "achieved_goal")), code)
