"""The distillation teacher: a learned goal-conditioned actor aimed at waypoints.

Given an archive's shortest path from a state to its goal, the learned actor reaches goals
it cannot reach straight on; the teacher labels states with that actor's pre-tanh action for
a student that sees only the target (DAgger, ``agrl distill``).
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule
from torch import nn

from agrl.modules.learn.her import GoalRelabeler
from agrl.modules.plan.archive_planner import ArchivePlanner
from agrl.modules.plan.waypoints import WaypointFollower


class WaypointTeacher:
    """``td -> pre-tanh action``: the learned actor aimed at a waypoint of the archive's
    shortest path from the state to its goal.

    Args:
        actor: the actor of :func:`~agrl.modules.make_td3_actor_critic` for a ``[-1, 1]``
            action box (its module an MLP ending with a tanh).
        relabeler: the env's goal inputs (writes a waypoint's code, policy goal and
            robot-frame goal where the goal's were).
        planner: the archive's shortest paths.
        tracker: each robot's current waypoint on a path planned at its episode's start
            (it reads ``"step_count"``); ``None``: the waypoint one ``spacing`` ahead on
            the path from the current state
            (:meth:`~agrl.modules.ArchivePlanner.next_waypoints`).

    Raises:
        ValueError: an actor whose module does not end with a tanh.
    """

    def __init__(
        self,
        actor: TensorDictModule,
        relabeler: GoalRelabeler,
        planner: ArchivePlanner,
        tracker: WaypointFollower | None = None,
    ) -> None:
        layers = list(getattr(actor, "module", []))
        if not layers or not isinstance(layers[-1], nn.Tanh):
            raise ValueError(
                "WaypointTeacher needs the actor of make_td3_actor_critic for a [-1, 1] action "
                f"box (an MLP ending with nn.Tanh), got {type(actor).__name__}"
            )
        self.actor = actor
        self.in_keys = list(actor.in_keys)
        self.trunk = nn.Sequential(*layers[:-1])
        self.relabeler = relabeler
        self.planner = planner
        self.tracker = tracker

    @torch.no_grad()
    def __call__(self, td: TensorDictBase) -> torch.Tensor:
        inputs = td.exclude("next").clone()
        achieved, goal = inputs["achieved_goal"], inputs["goal_state"]
        if self.tracker is None:
            waypoints = self.planner.next_waypoints(achieved, goal)
        else:
            waypoints = self.tracker(achieved, goal, first=inputs["step_count"] == 0)
        self.relabeler.write_goal(inputs, waypoints, prefixes=((),))
        return self.trunk(torch.cat([inputs[key] for key in self.in_keys], dim=-1))

    def act(self, td: TensorDictBase) -> TensorDictBase:
        """The teacher as a policy (writes ``"action"``)."""
        return td.set("action", self(td).tanh())
