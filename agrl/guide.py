"""Planner-guided collection: a share of the training episodes follow waypoints to their goal.

The policy learned on prior goals drives straight at its goal, and exploration noise around
it rarely tries the detour that a goal behind an obstacle needs (about 75 % of the held-out
goals on ``dots``). In a share ``fraction`` of the training episodes,
drawn per robot and per episode, the behaviour policy here is the same exploring actor, given
as its goal the current waypoint of a path planned through the exploration archive
(:class:`~agrl.modules.ArchivePlanner`) to the episode's own decoded goal. The transitions are
stored with the episode's goal, its inputs and its reward, not the waypoint's: TD3 is
off-policy, so it learns the value of the detour for the goal the episode was drawn with,
and hindsight relabelling treats these episodes like the others. Not in the paper
(``learn.guide_fraction``, 0: off).
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from agrl.modules import ArchivePlanner
from agrl.modules.learn.her import GoalRelabeler
from agrl.modules.plan.waypoint_goals import advance_waypoints, waypoint_at


def _pad(waypoints: torch.Tensor, length: int) -> torch.Tensor:
    """``waypoints [n, K, d]`` to ``length >= K`` waypoints, repeating the last (the goal)."""
    missing = length - waypoints.shape[1]
    return torch.cat((waypoints, waypoints[:, -1:].expand(-1, missing, -1)), dim=1)


class GuidedCollectionPolicy(TensorDictModuleBase):
    """The collector's policy: ``policy`` itself, or, in guided episodes, ``policy`` aiming
    at waypoints.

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
            raise ValueError(f"learn.guide_fraction must be in [0, 1], got {fraction!r}")
        if not reach_radius > 0:
            raise ValueError(f"reach_radius must be positive, got {reach_radius!r}")
        super().__init__()
        self.policy = policy
        self.relabeler = relabeler
        self.planner = planner
        self.reach_radius = float(reach_radius)
        self.fraction = float(fraction)
        self.in_keys = [*policy.in_keys, "is_init", "achieved_goal", "goal_state"]
        self.out_keys = list(policy.out_keys)
        self.generator = torch.Generator().manual_seed(seed)
        self.guided: torch.Tensor | None = None
        self.waypoints: torch.Tensor | None = None
        self.index: torch.Tensor | None = None

    def _start_episodes(self, td: TensorDictBase, starting: torch.Tensor) -> None:
        """Draws which of the starting episodes are guided and plans their waypoints."""
        n = len(starting)
        achieved = td.get("achieved_goal")
        draw = torch.rand(n, generator=self.generator).to(achieved.device) < self.fraction
        self.guided = torch.where(starting, draw, self.guided)
        self.index = torch.where(starting, 0, self.index)
        planned = self.planner.plan(achieved[starting], td.get("goal_state")[starting])
        length = max(planned.shape[1], self.waypoints.shape[1])
        self.waypoints = _pad(self.waypoints, length)
        self.waypoints[starting] = _pad(planned, length).to(self.waypoints)

    def current_waypoint(self) -> torch.Tensor:
        """Each robot's current waypoint ``[n, goal_dim]`` (goal features)."""
        return waypoint_at(self.waypoints, self.index)

    @torch.no_grad()
    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        if self.fraction == 0.0:
            return self.policy(tensordict)
        starting = tensordict.get("is_init").reshape(-1)
        if self.guided is None:  # episodes under way when the guide is first called: unguided
            achieved = tensordict.get("achieved_goal")
            self.guided = torch.zeros_like(starting)
            self.index = torch.zeros(len(starting), dtype=torch.long, device=achieved.device)
            self.waypoints = achieved[:, None].clone()
        if starting.any():
            self._start_episodes(tensordict, starting)
        achieved = tensordict.get("achieved_goal")
        self.index = advance_waypoints(self.waypoints, self.index, achieved, self.reach_radius)
        if not self.guided.any():
            return self.policy(tensordict)
        inputs = tensordict.clone()
        guided = inputs[self.guided]
        self.relabeler.write_goal(guided, self.current_waypoint()[self.guided], prefixes=((),))
        inputs[self.guided] = guided
        actions = self.policy(inputs)
        return tensordict.update(actions.select(*self.out_keys))

    def rng_state(self) -> torch.Tensor:
        """The state of the draw of guided episodes (episodes start at batch boundaries, so
        nothing else carries over a checkpoint taken between batches)."""
        return self.generator.get_state()

    def set_rng_state(self, state: torch.Tensor) -> None:
        self.generator.set_state(state)
