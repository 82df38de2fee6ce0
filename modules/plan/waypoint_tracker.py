"""Each robot's current waypoint on a path planned once per episode, re-planned when it strays.

:meth:`~agrl.modules.ArchivePlanner.next_waypoints` answers any state with the waypoint one
``spacing`` ahead on the shortest path from there: a carrot that moves with the robot. A
deterministic policy can then hold still for good: when the straight line to the carrot
runs into an obstacle (the chord of a convex obstacle's border, or a goal behind the robot
that it reverses toward), the robot does not move, so neither does the carrot. Fixed
waypoints, passed one after the other as :class:`~agrl.modules.WaypointGoals` does, change
their bearing as the robot moves. The tracker keeps such a plan per robot: planned from the
robot's state at its episode's first step (:meth:`~agrl.modules.ArchivePlanner.plan`),
advanced within ``reach_radius``, and planned again from where the robot is once it is
farther than ``replan_distance`` from its current waypoint (a robot driven off the plan, as
a DAgger student's robot is).

Example:
    >>> import torch
    >>> from agrl.modules import ArchivePlanner, WaypointTracker
    >>> line = torch.stack([torch.arange(0.0, 101.0, 5.0), torch.zeros(21)], dim=-1)
    >>> tracker = WaypointTracker(
    ...     ArchivePlanner(line, link_radius=6.0, spacing=25.0), reach_radius=10.0,
    ...     replan_distance=40.0)
    >>> target = torch.tensor([[100.0, 0.0]])
    >>> tracker(torch.tensor([[0.0, 0.0]]), target, first=torch.tensor([True])).tolist()
    [[25.0, 0.0]]
    >>> tracker(torch.tensor([[10.0, 0.0]]), target, first=torch.tensor([False])).tolist()
    [[25.0, 0.0]]
    >>> tracker(torch.tensor([[20.0, 0.0]]), target, first=torch.tensor([False])).tolist()
    [[50.0, 0.0]]
"""

from __future__ import annotations

import torch

from agrl.modules.plan.archive_planner import ArchivePlanner
from agrl.modules.plan.waypoint_goals import advance_waypoints, waypoint_at


def _pad(waypoints: torch.Tensor, length: int) -> torch.Tensor:
    """``[n, K, d]`` padded to ``[n, length, d]`` with each row's last waypoint (its target)."""
    missing = length - waypoints.shape[-2]
    return torch.cat((waypoints, waypoints[:, -1:].expand(-1, missing, -1)), dim=-2)


class WaypointTracker:
    """``(achieved, targets, first) -> [n, goal_dim]``: each robot's current waypoint.

    Args:
        planner: plans each path through the exploration archive.
        reach_radius: a waypoint is passed on coming this close (goal-feature units).
        replan_distance: a robot farther than this from its current waypoint gets a new
            plan from where it is (at least ``reach_radius``).

    Raises:
        ValueError: a non-positive ``reach_radius``, or ``replan_distance < reach_radius``.
    """

    def __init__(self, planner: ArchivePlanner, reach_radius: float, replan_distance: float):
        if not reach_radius > 0:
            raise ValueError(f"reach_radius must be positive, got {reach_radius!r}")
        if not replan_distance >= reach_radius:
            raise ValueError(
                f"replan_distance must be >= reach_radius ({reach_radius}), got {replan_distance!r}"
            )
        self.planner = planner
        self.reach_radius = float(reach_radius)
        self.replan_distance = float(replan_distance)
        self.waypoints: torch.Tensor | None = None
        self.index: torch.Tensor | None = None

    @torch.no_grad()
    def __call__(
        self, achieved: torch.Tensor, targets: torch.Tensor, first: torch.Tensor
    ) -> torch.Tensor:
        """The current waypoints ``[n, goal_dim]``.

        Args:
            achieved: the robots' goal features ``[n, goal_dim]``.
            targets: their targets ``[n, goal_dim]``.
            first: ``[n]`` bool, the robots at their episode's first step (planned afresh).
        """
        device = targets.device
        achieved, targets, first = achieved.cpu(), targets.cpu(), first.reshape(-1).cpu()
        if self.waypoints is None or len(self.waypoints) != len(achieved):
            replan = torch.ones(len(achieved), dtype=torch.bool)
            self.waypoints = targets[:, None].clone()
            self.index = torch.zeros(len(achieved), dtype=torch.long)
        else:
            self.index = advance_waypoints(self.waypoints, self.index, achieved, self.reach_radius)
            current = waypoint_at(self.waypoints, self.index)
            replan = first | ((achieved - current).norm(dim=-1) > self.replan_distance)
        if replan.any():
            fresh = self.planner.plan(achieved[replan], targets[replan])
            length = max(fresh.shape[-2], self.waypoints.shape[-2])
            self.waypoints = _pad(self.waypoints, length)
            self.waypoints[replan] = _pad(fresh, length)
            self.index = torch.where(replan, 0, self.index)
        return waypoint_at(self.waypoints, self.index).to(device)
