"""Waypoint following: each robot's path of waypoints and the waypoint it aims at now.

A :class:`WaypointFollower` keeps one path per robot, ``[n, K, goal_dim]`` whose last
waypoint is the robot's target, and the index of its current waypoint: it moves on once the
robot comes within ``reach_radius`` and keeps the target to the end. With a planner
(:class:`~agrl.modules.ArchivePlanner`) it plans the paths through the exploration archive
and plans again from where a robot is once it strays farther than ``replan_distance`` from
its waypoint (a robot driven off the plan, as a DAgger student's robot is).

Why a path planned once, not the waypoint one ``spacing`` ahead of each state
(:meth:`~agrl.modules.ArchivePlanner.next_waypoints`): such a carrot moves with the robot,
so a deterministic policy can hold still for good where the straight line to the carrot
runs into an obstacle (the robot does not move, so neither does the carrot).

Three parts aim a goal-conditioned policy at the current waypoints:
:class:`WaypointGoals` (a transform, for evaluation), :class:`GuidedCollectionPolicy` (a
share of the training episodes) and :class:`~agrl.modules.WaypointTeacher` (distillation).

Example:
    >>> import torch
    >>> from agrl.modules import ArchivePlanner, WaypointFollower
    >>> line = torch.stack([torch.arange(0.0, 101.0, 5.0), torch.zeros(21)], dim=-1)
    >>> follower = WaypointFollower(
    ...     reach_radius=10.0, planner=ArchivePlanner(line, link_radius=6.0, spacing=25.0),
    ...     replan_distance=40.0)
    >>> target = torch.tensor([[100.0, 0.0]])
    >>> follower(torch.tensor([[0.0, 0.0]]), target, first=torch.tensor([True])).tolist()
    [[25.0, 0.0]]
    >>> follower(torch.tensor([[10.0, 0.0]]), target, first=torch.tensor([False])).tolist()
    [[25.0, 0.0]]
    >>> follower(torch.tensor([[20.0, 0.0]]), target, first=torch.tensor([False])).tolist()
    [[50.0, 0.0]]
"""

from __future__ import annotations

import math

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from tensordict.utils import NestedKey
from torchrl.envs import Transform

from agrl.modules.goals.base import GoalModel
from agrl.modules.learn.her import GoalRelabeler
from agrl.modules.plan.archive_planner import ArchivePlanner


def waypoint_at(values: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
    """The entry of ``values`` ``[*batch, K, dim]`` at each robot's waypoint ``index``
    ``[*batch]``, ``[*batch, dim]``."""
    gather = index[..., None, None].expand(*index.shape, 1, values.shape[-1])
    return values.gather(-2, gather).squeeze(-2)


def _pad(waypoints: torch.Tensor, length: int) -> torch.Tensor:
    """``[*batch, K, d]`` padded to ``length >= K`` waypoints with each path's last (its
    target)."""
    missing = length - waypoints.shape[-2]
    return torch.cat(
        (waypoints, waypoints[..., -1:, :].expand(*waypoints.shape[:-2], missing, -1)), -2
    )


class WaypointFollower:
    """Each robot's path of waypoints and its current waypoint.

    Args:
        reach_radius: a waypoint is passed on coming this close (goal-feature units).
        planner: plans paths through the archive (:meth:`plan`, :meth:`__call__`); ``None``
            for paths given with :meth:`set_paths`.
        replan_distance: in :meth:`__call__`, a robot farther than this from its current
            waypoint gets a new path from where it is (at least ``reach_radius``; default:
            never).

    Attributes:
        waypoints: the paths ``[*batch, K, goal_dim]`` (``None`` before the first).
        index: each robot's current waypoint ``[*batch]``.

    Raises:
        ValueError: a non-positive ``reach_radius``, or ``replan_distance < reach_radius``.
    """

    def __init__(
        self,
        reach_radius: float,
        planner: ArchivePlanner | None = None,
        replan_distance: float = math.inf,
    ) -> None:
        if not reach_radius > 0:
            raise ValueError(f"reach_radius must be positive, got {reach_radius!r}")
        if not replan_distance >= reach_radius:
            raise ValueError(
                f"replan_distance must be >= reach_radius ({reach_radius}), got {replan_distance!r}"
            )
        self.reach_radius = float(reach_radius)
        self.planner = planner
        self.replan_distance = float(replan_distance)
        self.waypoints: torch.Tensor | None = None
        self.index: torch.Tensor | None = None

    def set_paths(self, waypoints: torch.Tensor, robots: torch.Tensor | None = None) -> None:
        """Gives new paths, each robot starting at its first waypoint.

        Args:
            waypoints: ``[*batch, K, goal_dim]`` for every robot, or ``[m, K, goal_dim]`` for
                the ``m`` robots of ``robots``.
            robots: ``[n]`` bool, the robots whose paths change (default: all, which also
                sets the batch).
        """
        if robots is None or self.waypoints is None:
            self.waypoints = waypoints
            self.index = torch.zeros(
                waypoints.shape[:-2], dtype=torch.long, device=waypoints.device
            )
            return
        length = max(waypoints.shape[-2], self.waypoints.shape[-2])
        self.waypoints = _pad(self.waypoints, length)
        self.waypoints[robots] = _pad(waypoints, length).to(self.waypoints)
        self.index = torch.where(robots, 0, self.index)

    def plan(
        self, achieved: torch.Tensor, targets: torch.Tensor, robots: torch.Tensor | None = None
    ) -> None:
        """New paths planned from ``achieved`` to ``targets`` (``[n, goal_dim]``) for
        ``robots`` (``[n]`` bool, default all)."""
        if robots is None:
            self.set_paths(self.planner.plan(achieved, targets))
        else:
            self.set_paths(self.planner.plan(achieved[robots], targets[robots]), robots)

    def rewind(self, robots: torch.Tensor | None = None) -> None:
        """Sends ``robots`` (``[*batch]`` bool, default all) back to their first waypoint."""
        start = torch.zeros_like(self.index)
        self.index = start if robots is None else torch.where(robots, start, self.index)

    def advance(self, achieved: torch.Tensor) -> torch.Tensor:
        """Moves past the waypoints reached at ``achieved`` ``[*batch, goal_dim]`` (the last,
        the target, is kept) and returns the current ones."""
        current = waypoint_at(self.waypoints, self.index)
        reached = (achieved - current).norm(dim=-1) <= self.reach_radius
        last = self.waypoints.shape[-2] - 1
        self.index = torch.where(reached & (self.index < last), self.index + 1, self.index)
        return self.current()

    def current(self, values: torch.Tensor | None = None) -> torch.Tensor:
        """The current waypoints ``[*batch, goal_dim]``, or the entries of ``values``
        ``[*batch, K, dim]`` (a per-waypoint quantity, e.g. codes) at them."""
        return waypoint_at(self.waypoints if values is None else values, self.index)

    @torch.no_grad()
    def __call__(
        self, achieved: torch.Tensor, targets: torch.Tensor, first: torch.Tensor
    ) -> torch.Tensor:
        """Tracks planned paths: plans at each episode's first step and for robots that
        strayed, advances the others; returns the current waypoints ``[n, goal_dim]``.

        Args:
            achieved: the robots' goal features ``[n, goal_dim]``.
            targets: their targets ``[n, goal_dim]``.
            first: ``[n]`` bool, the robots at their episode's first step.
        """
        device = targets.device
        achieved, targets, first = achieved.cpu(), targets.cpu(), first.reshape(-1).cpu()
        if self.waypoints is None or len(self.waypoints) != len(achieved):
            self.set_paths(targets[:, None].clone())
            replan = torch.ones(len(achieved), dtype=torch.bool)
        else:
            current = self.advance(achieved)
            replan = first | ((achieved - current).norm(dim=-1) > self.replan_distance)
        if replan.any():
            self.plan(achieved, targets, replan)
        return self.current().to(device)


class WaypointGoals(Transform):
    """Sets each sub-env's goal to its current waypoint and advances on arrival: a transform
    for evaluation.

    Placed after a :class:`~agrl.modules.GoalTransform`, it replaces the episode's goal by
    each sub-env's current waypoint (its code under ``"goal"``, the code's decoded mean under
    ``"goal_state"``, as in training). Transforms after it (the policy's goal normalisation,
    :class:`~agrl.modules.RobotFrameGoal`) see the current waypoint. The rewards the goal
    transform writes stay those of the episode's goal.

    Args:
        goal_model: encodes the waypoints into the codes the policy is conditioned on.
        reach_radius: distance (goal-feature units) at which a waypoint counts as reached.
        achieved_goal_key: the goal features the env writes.
        goal_key: the goal code.
        goal_state_key: the decoded goal in goal-feature units.

    Raises:
        ValueError: a non-positive ``reach_radius``; at reset, waypoints that were not set or
            whose batch differs from the env's.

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

    def __init__(
        self,
        goal_model: GoalModel,
        reach_radius: float,
        achieved_goal_key: NestedKey = "achieved_goal",
        goal_key: NestedKey = "goal",
        goal_state_key: NestedKey = "goal_state",
    ) -> None:
        follower = WaypointFollower(reach_radius)
        super().__init__(in_keys=[achieved_goal_key], out_keys=[goal_key, goal_state_key])
        self.goal_model = goal_model
        self.follower = follower
        self.achieved_goal_key = achieved_goal_key
        self.goal_key = goal_key
        self.goal_state_key = goal_state_key
        self._codes: torch.Tensor | None = None
        self._decoded: torch.Tensor | None = None

    @property
    def waypoints(self) -> torch.Tensor | None:
        """The waypoints ``[*batch, K, goal_dim]`` set last."""
        return self.follower.waypoints

    @torch.no_grad()
    def set_waypoints(self, waypoints: torch.Tensor) -> None:
        """Sets the waypoints ``[*batch, K, goal_dim]`` (the last one: the target), used
        from the next reset on."""
        if waypoints.ndim < 2 or waypoints.shape[-1] != self.goal_model.goal_dim:
            raise ValueError(
                f"waypoints must be [*batch, K, {self.goal_model.goal_dim}], got "
                f"{tuple(waypoints.shape)}"
            )
        self.follower.set_paths(waypoints)
        self._codes = self.goal_model.encode(waypoints.to(self.goal_model.device))
        self._decoded = self.goal_model.decode(self._codes)[0]

    def _write(self, tensordict: TensorDictBase) -> TensorDictBase:
        device = tensordict.device
        tensordict.set(self.goal_key, self.follower.current(self._codes).to(device))
        tensordict.set(self.goal_state_key, self.follower.current(self._decoded).to(device))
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
        self.follower.rewind(
            None if reset is None else reset.reshape(batch).to(self.waypoints.device)
        )
        return self._write(tensordict_reset)

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        self.follower.advance(next_tensordict.get(self.achieved_goal_key).to(self.waypoints.device))
        return self._write(next_tensordict)


class GuidedCollectionPolicy(TensorDictModuleBase):
    """A collector's policy that, in a share ``fraction`` of the episodes (drawn per robot
    and per episode), aims ``policy`` at the waypoints of a path planned to the episode's
    decoded goal.

    Exploration noise around a policy that drives straight at its goal rarely tries the
    detour that a goal behind an obstacle needs. The transitions keep the episode's goal,
    its inputs and its reward, not the waypoint's: TD3 is off-policy, so it learns the value
    of the detour for the goal the episode was drawn with, and hindsight relabelling treats
    these episodes like the others. Not in the paper.

    The env must mark the first step of each episode (``"is_init"``: TorchRL's
    ``InitTracker`` transform).

    Args:
        policy: the exploring actor (writes ``"action"``).
        relabeler: the training env's goal inputs (derives the code, the policy goal and the
            robot-frame goal of a waypoint).
        planner: plans the waypoints from an episode's start to its decoded goal.
        reach_radius: a waypoint is passed on coming this close (goal-feature units).
        fraction: share of the episodes that are guided, in ``[0, 1]``.
        seed: seeds the draw of the guided episodes.

    Raises:
        ValueError: ``fraction`` outside ``[0, 1]`` or a non-positive ``reach_radius``.
    """

    def __init__(
        self,
        policy: TensorDictModuleBase,
        relabeler: GoalRelabeler,
        planner: ArchivePlanner,
        reach_radius: float,
        fraction: float,
        seed: int,
    ) -> None:
        if not 0.0 <= fraction <= 1.0:
            raise ValueError(f"fraction must be in [0, 1], got {fraction!r}")
        super().__init__()
        self.follower = WaypointFollower(reach_radius, planner)
        self.policy = policy
        self.relabeler = relabeler
        self.fraction = float(fraction)
        self.in_keys = [*policy.in_keys, "is_init", "achieved_goal", "goal_state"]
        self.out_keys = list(policy.out_keys)
        self.generator = torch.Generator().manual_seed(seed)
        self.guided: torch.Tensor | None = None

    @property
    def waypoints(self) -> torch.Tensor | None:
        """Each robot's path ``[n, K, goal_dim]``."""
        return self.follower.waypoints

    def _start_episodes(self, td: TensorDictBase, starting: torch.Tensor) -> None:
        """Draws which of the starting episodes are guided and plans their waypoints."""
        achieved = td.get("achieved_goal")
        draw = torch.rand(len(starting), generator=self.generator).to(achieved.device)
        self.guided = torch.where(starting, draw < self.fraction, self.guided)
        self.follower.plan(achieved, td.get("goal_state"), starting)

    @torch.no_grad()
    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        if self.fraction == 0.0:
            return self.policy(tensordict)
        starting = tensordict.get("is_init").reshape(-1)
        achieved = tensordict.get("achieved_goal")
        if self.guided is None:  # episodes under way when the guide is first called: unguided
            self.guided = torch.zeros_like(starting)
            self.follower.set_paths(achieved[:, None].clone())
        if starting.any():
            self._start_episodes(tensordict, starting)
        waypoints = self.follower.advance(achieved)
        if not self.guided.any():
            return self.policy(tensordict)
        inputs = tensordict.clone()
        guided = inputs[self.guided]
        self.relabeler.write_goal(guided, waypoints[self.guided], prefixes=((),))
        inputs[self.guided] = guided
        actions = self.policy(inputs)
        return tensordict.update(actions.select(*self.out_keys))

    def rng_state(self) -> torch.Tensor:
        """The state of the draw of guided episodes (episodes start at batch boundaries, so
        nothing else carries over a checkpoint taken between batches)."""
        return self.generator.get_state()

    def set_rng_state(self, state: torch.Tensor) -> None:
        self.generator.set_state(state)
