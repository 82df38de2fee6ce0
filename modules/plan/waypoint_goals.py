"""Waypoints handed to a goal-conditioned policy one after the other, as a TorchRL transform.

Placed after a :class:`~agrl.modules.GoalTransform`, it replaces the episode's goal by each
sub-env's current waypoint (its code under ``"goal"``, the code's decoded mean under
``"goal_state"``, as in training) and moves on to the next waypoint once the robot is within
``reach_radius`` of it; the last waypoint is the target and is kept to the end. Transforms
after it (the policy's goal normalisation, :class:`~agrl.modules.RobotFrameGoal`) see the
current waypoint.
The rewards the goal transform writes stay those of the previous waypoint: this is a
transform for evaluation, not for training.

Example:
    >>> import torch
    >>> from torchrl.envs import Compose, TransformedEnv
    >>> from agrl.envs import DiffDriveEnv
    >>> from agrl.modules import GoalTransform, IdentityGoalModel, WaypointGoals
    >>> model = IdentityGoalModel(2, low=[0.0, 0.0], high=[600.0, 600.0])
    >>> waypoints = WaypointGoals(model, reach_radius=15.0)
    >>> env = TransformedEnv(DiffDriveEnv(num_envs=1), Compose(GoalTransform(model), waypoints))
    >>> waypoints.set_waypoints(torch.tensor([[[505.0, 500.0], [300.0, 500.0]]]))
    >>> td = env.rollout(3)  # the start (500, 500) is within 15 units of the first waypoint
    >>> td["goal_state"][0, :, 0].tolist()
    [505.0, 300.0, 300.0]
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.envs import Transform

from agrl.modules.goals.base import GoalModel


def waypoint_at(values: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
    """The entry of ``values`` ``[*batch, K, dim]`` at each sub-env's waypoint ``index``
    ``[*batch]``, ``[*batch, dim]``."""
    gather = index[..., None, None].expand(*index.shape, 1, values.shape[-1])
    return values.gather(-2, gather).squeeze(-2)


def advance_waypoints(
    waypoints: torch.Tensor, index: torch.Tensor, achieved: torch.Tensor, reach_radius: float
) -> torch.Tensor:
    """The waypoint ``index`` after a step to ``achieved``: the next one where the current one
    is within ``reach_radius``, the last one (the target) kept to the end."""
    reached = (achieved - waypoint_at(waypoints, index)).norm(dim=-1) <= reach_radius
    return torch.where(reached & (index < waypoints.shape[-2] - 1), index + 1, index)


class WaypointGoals(Transform):
    """Sets each sub-env's goal to its current waypoint and advances on arrival.

    Args:
        goal_model: encodes the waypoints into the codes the policy is conditioned on.
        reach_radius: distance (goal-feature units) at which a waypoint counts as reached.
        achieved_goal_key: the goal features the env writes.
        goal_key: the goal code.
        goal_state_key: the decoded goal in goal-feature units.

    Raises:
        ValueError: a non-positive ``reach_radius``; at reset, waypoints that were not set or
            whose batch differs from the env's.
    """

    def __init__(
        self,
        goal_model: GoalModel,
        reach_radius: float,
        achieved_goal_key: NestedKey = "achieved_goal",
        goal_key: NestedKey = "goal",
        goal_state_key: NestedKey = "goal_state",
    ) -> None:
        if not reach_radius > 0:
            raise ValueError(f"reach_radius must be positive, got {reach_radius!r}")
        super().__init__(in_keys=[achieved_goal_key], out_keys=[goal_key, goal_state_key])
        self.goal_model = goal_model
        self.reach_radius = float(reach_radius)
        self.achieved_goal_key = achieved_goal_key
        self.goal_key = goal_key
        self.goal_state_key = goal_state_key
        self.waypoints: torch.Tensor | None = None
        self._codes: torch.Tensor | None = None
        self._decoded: torch.Tensor | None = None
        self._index: torch.Tensor | None = None

    @torch.no_grad()
    def set_waypoints(self, waypoints: torch.Tensor) -> None:
        """Sets the waypoints ``[*batch, K, goal_dim]`` (the last one: the target), used
        from the next reset on."""
        if waypoints.ndim < 2 or waypoints.shape[-1] != self.goal_model.goal_dim:
            raise ValueError(
                f"waypoints must be [*batch, K, {self.goal_model.goal_dim}], got "
                f"{tuple(waypoints.shape)}"
            )
        self.waypoints = waypoints
        self._codes = self.goal_model.encode(waypoints.to(self.goal_model.device))
        self._decoded = self.goal_model.decode(self._codes)[0]

    def _write(self, tensordict: TensorDictBase) -> TensorDictBase:
        device = tensordict.device
        tensordict.set(self.goal_key, waypoint_at(self._codes, self._index).to(device))
        tensordict.set(self.goal_state_key, waypoint_at(self._decoded, self._index).to(device))
        return tensordict

    def _reset(
        self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase
    ) -> TensorDictBase:
        if self.waypoints is None:
            raise ValueError("WaypointGoals: call set_waypoints before resetting the env")
        batch = tensordict_reset.batch_size
        if self.waypoints.shape[:-2] != batch:
            raise ValueError(
                f"WaypointGoals: waypoints for batch {tuple(self.waypoints.shape[:-2])}, but "
                f"the env's batch is {tuple(batch)}"
            )
        reset = tensordict.get("_reset", None) if tensordict is not None else None
        start = torch.zeros(batch, dtype=torch.long, device=self.waypoints.device)
        if reset is None or self._index is None:
            self._index = start
        else:
            self._index = torch.where(reset.reshape(batch).to(start.device), start, self._index)
        return self._write(tensordict_reset)

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        achieved = next_tensordict.get(self.achieved_goal_key).to(self.waypoints.device)
        self._index = advance_waypoints(self.waypoints, self._index, achieved, self.reach_radius)
        return self._write(next_tensordict)
