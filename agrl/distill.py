"""The planner as the actor's teacher: imitate the actor aiming at the path's next waypoint.

The actor learned on prior goals reaches goals in line of sight and, given waypoints planned
through the exploration archive, every target (``eval_waypoints/...``), but given a target
behind an obstacle it drives at it and stays there (reference/learning-notes.md: 75 % of
the held-out targets on ``dots`` need a detour). :class:`WaypointTeacher` turns the
planner into a training signal for the policy that sees only the goal: for each sampled
transition, its target action is that of a frozen copy of the actor (taken once it follows
waypoints, ``learn.imitation_start``) with the goal replaced by the first waypoint of the
archive's shortest path from the transition's state to its goal
(:meth:`~agrl.modules.ArchivePlanner.next_waypoints`). :class:`~agrl.modules.TD3Update`
adds the imitation error to the actor loss (``learn.imitation_weight``). The copy is frozen
because the learner itself as its teacher collapses: a goal-blind actor imitates itself
perfectly (measured: 0 % success from 205k env steps on). Evaluation is unchanged: the
policy gets the target's code and nothing else. Not in the paper.
"""

from __future__ import annotations

import copy
from typing import Any

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from agrl.her import GoalRelabeler
from agrl.modules import ArchivePlanner
from agrl.modules.actor_critic import PRE_TANH_KEY


class WaypointTeacher:
    """``batch -> pre-tanh actions``: a frozen actor's output toward each transition's next
    waypoint (its ``"action_pre_tanh"``, what :class:`~agrl.modules.TD3Update` imitates).

    Args:
        relabeler: the training env's goal inputs (derives the code, the policy goal and the
            robot-frame goal of a waypoint).
        planner: the archive's shortest paths.
        achieved_goal_key: the goal features of the transition's state.
        goal_state_key: the transition's goal, in goal features.
    """

    def __init__(
        self,
        relabeler: GoalRelabeler,
        planner: ArchivePlanner,
        achieved_goal_key: str = "achieved_goal",
        goal_state_key: str = "goal_state",
    ) -> None:
        self.actor: TensorDictModuleBase | None = None
        self.relabeler = relabeler
        self.planner = planner
        self.achieved_goal_key = achieved_goal_key
        self.goal_state_key = goal_state_key

    def freeze(self, actor: TensorDictModuleBase) -> None:
        """Makes a copy of ``actor`` (as it is now) the teacher's actor."""
        self.actor = copy.deepcopy(actor).requires_grad_(False)

    def state_dict(self) -> dict[str, Any]:
        """The frozen actor's parameters (empty before :meth:`freeze`)."""
        return {} if self.actor is None else {"actor": self.actor.state_dict()}

    def load_state_dict(self, state: dict[str, Any], actor: TensorDictModuleBase) -> None:
        """Restores what :meth:`state_dict` saved into a copy of ``actor`` (the learner)."""
        if state:
            self.freeze(actor)
            self.actor.load_state_dict(state["actor"])

    @torch.no_grad()
    def __call__(self, batch: TensorDictBase) -> torch.Tensor:
        if self.actor is None:
            raise RuntimeError("WaypointTeacher has no actor yet: call freeze(actor) first")
        inputs = batch.exclude("next").clone()
        waypoints = self.planner.next_waypoints(
            inputs.get(self.achieved_goal_key), inputs.get(self.goal_state_key)
        )
        self.relabeler.write_goal(inputs, waypoints, prefixes=((),))
        return self.actor(inputs).get(PRE_TANH_KEY)
