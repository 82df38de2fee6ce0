"""The decoded goal in the robot's own frame, appended to the policy observation.

Measured on the mobile robot as the one input that clearly helped TD3 there (see the
README): the policy no longer has to learn the rotation from world to robot coordinates.
It is derived from ``"goal_state"`` at every step, never stored apart from the observation,
and the paper's latent code stays the goal the policy is conditioned on.

Example:
    >>> import torch
    >>> from torchrl.envs import Compose, TransformedEnv
    >>> from agrl.envs import DiffDriveEnv
    >>> from agrl.modules import GoalTransform, IdentityGoalModel, RobotFrameGoal
    >>> model = IdentityGoalModel(2, low=[0.0, 0.0], high=[600.0, 600.0])
    >>> env = TransformedEnv(
    ...     DiffDriveEnv(num_envs=2), Compose(GoalTransform(model, seed=0), RobotFrameGoal()))
    >>> env.reset()["observation"].shape
    torch.Size([2, 6])
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.data import Composite, Unbounded
from torchrl.envs import Transform


class RobotFrameGoal(Transform):
    """Appends ``R(-theta) (goal_xy - robot_xy) / scale`` to ``observation_key``.

    With ``rotate=False`` it appends the plain offset ``(goal - pose) / scale`` over all goal
    features instead (the arm: the joint-space error, ``pose_key="achieved_goal"``).

    Args:
        scale: divides the offset (units per unit of input: small enough that goals a few
            steps away still give inputs far from 0).
        pose_key: the robot pose ``(x, y, theta)`` (with ``rotate=False``: goal features).
        rotate: express the offset in the robot's heading frame (the mobile robot).
        goal_state_key: the decoded goal ``(x, y)`` (written by the goal transform).
        observation_key: the policy observation to extend.
    """

    def __init__(
        self,
        scale: float = 600.0,
        pose_key: str = "state",
        goal_state_key: str = "goal_state",
        observation_key: str = "observation",
        rotate: bool = True,
    ) -> None:
        super().__init__(in_keys=[pose_key, goal_state_key], out_keys=[observation_key])
        self.scale = float(scale)
        self.rotate = bool(rotate)
        self.pose_key = pose_key
        self.goal_state_key = goal_state_key
        self.observation_key = observation_key

    def relative_goal(self, pose: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        """The goal's offset in the robot frame ``[..., 2]`` (``rotate=False``: the offset
        ``[..., goal_dim]``)."""
        if not self.rotate:
            return (goal - pose) / self.scale
        offset = (goal[..., :2] - pose[..., :2]) / self.scale
        cos, sin = pose[..., 2].cos(), pose[..., 2].sin()
        dx, dy = offset.unbind(-1)
        return torch.stack((cos * dx + sin * dy, cos * dy - sin * dx), dim=-1)

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        relative = self.relative_goal(
            next_tensordict.get(self.pose_key), next_tensordict.get(self.goal_state_key)
        )
        observation = next_tensordict.get(self.observation_key)
        return next_tensordict.set(self.observation_key, torch.cat((observation, relative), -1))

    def _reset(
        self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase
    ) -> TensorDictBase:
        return self._call(tensordict_reset)

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        spec = observation_spec[self.observation_key]
        width = 2 if self.rotate else observation_spec[self.goal_state_key].shape[-1]
        shape = (*spec.shape[:-1], spec.shape[-1] + width)
        observation_spec[self.observation_key] = Unbounded(
            shape=shape, dtype=spec.dtype, device=spec.device
        )
        return observation_spec
