"""Stage 4, evaluate: the deterministic policy on held-out valid targets (paper section V).

The targets come from the env's ``sample_valid_goals`` with a fixed seed (the same for every
run, never the training archive). The policy is given the target's encoding (VAE encoder
mean, VQ-VAE nearest code, the raw target for the identity model) and nothing else about
it: inputs derived from the goal (the robot-frame goal) use the code's decoded mean, as in
training. Distances are measured to the true target, in goal-feature units.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import torch
from omegaconf import DictConfig
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torchrl.envs import EnvBase, TransformedEnv
from torchrl.envs.utils import ExplorationType, set_exploration_type

from agrl.factories import make_goal_env, make_planner, waypoint_options
from agrl.modules import (
    GoalModel,
    WaypointGoals,
    reconstruction_distances,
)
from agrl.seeding import spawn_seeds


@dataclass(frozen=True)
class EvalResult:
    """The paper's metrics over the held-out targets.

    Attributes:
        success: fraction of episodes ending within ``success_threshold`` of their target.
        final_distance_mean: mean final distance to the target.
        final_distance_median: median final distance to the target.
        sum_sq_error: mean over targets of the per-episode sum of squared distances (the
            paper's metric).
        n_targets: number of targets.
        env_steps: training env steps when evaluated.
    """

    success: float
    final_distance_mean: float
    final_distance_median: float
    sum_sq_error: float
    n_targets: int
    env_steps: int

    def as_metrics(self, prefix: str = "eval/") -> dict[str, float]:
        """The metrics under their ``eval/...`` names (``prefix`` + field name)."""
        values = dataclasses.asdict(self)
        return {f"{prefix}{k}": float(v) for k, v in values.items() if k != "env_steps"}


@dataclass(frozen=True)
class TargetReconstruction:
    """How well the goal space expresses the held-out targets: the ceiling of the success
    of a policy that reaches exactly the decoded goals it is given.

    Attributes:
        success: fraction of targets whose code decodes within ``success_threshold``.
        distance_median: median distance between a target and its code's decoded mean.
    """

    success: float
    distance_median: float


def evaluation_seeds(cfg: DictConfig) -> list[int]:
    """The seeds of the evaluation env and of its goal sampler (unused with given codes from
    the fixed start): streams spawned from ``learn.eval_seed``, whose own stream draws the
    held-out targets, the same for every run."""
    return spawn_seeds(cfg.learn.eval_seed, 2)


class Evaluator:
    """Evaluates actors on a fixed set of held-out targets.

    With ``env.waypoints.enabled`` it also evaluates the actor following waypoints planned
    through the exploration archive (:class:`~agrl.modules.ArchivePlanner`,
    :class:`~agrl.modules.WaypointGoals`): an extension of the paper's protocol, reported
    apart from it. The planner, like the policy, knows each target only through its code: it
    plans to the code's decoded mean, so planner and policy together are an agent given
    nothing but the target's encoding.

    ``reconstruction`` (a :class:`TargetReconstruction`) says how many targets the goal
    space can express at all: a policy given a target's code aims at its decoded mean.

    Args:
        cfg: the run config (``env``, ``reward``, ``learn.eval_targets``, ``learn.eval_seed``,
            ``learn.success_threshold``, ``env.waypoints``).
        goal_model: the goal model the policy is conditioned through.
        archive_goals: the exploration archive's goal features (needed for waypoints).
        targets: targets ``[n, goal_dim]`` (goal-feature units) to evaluate on instead of the
            held-out ones.
        waypoints: also evaluate with waypoints when ``env.waypoints`` enables them; ``False``:
            the paper's protocol only.

    Raises:
        ValueError: waypoints enabled without ``archive_goals``.
    """

    def __init__(
        self,
        cfg: DictConfig,
        goal_model: GoalModel,
        archive_goals: torch.Tensor | None = None,
        targets: torch.Tensor | None = None,
        waypoints: bool = True,
    ) -> None:
        learn = cfg.learn
        self.env_seeds = evaluation_seeds(cfg)
        n = learn.eval_targets if targets is None else len(targets)
        self.env = make_goal_env(cfg, goal_model, n, *self.env_seeds)
        if targets is None:
            # A CPU generator: the same held-out targets whatever device the run is on.
            generator = torch.Generator().manual_seed(learn.eval_seed)
            self.targets = self.base_env.sample_valid_goals(n, generator).to(self.env.device)
        else:
            self.targets = targets.to(self.env.device, torch.float32)
        with torch.no_grad():
            self.codes = goal_model.encode(self.targets.to(goal_model.device)).to(self.env.device)
        self.threshold = float(learn.success_threshold)
        error = reconstruction_distances(goal_model, self.targets)
        self.reconstruction = TargetReconstruction(
            success=float((error <= self.threshold).float().mean()),
            distance_median=float(error.median()),
        )
        self.max_steps = int(self.base_env.max_steps)
        self.waypoint_env: TransformedEnv | None = None
        self.waypoints: torch.Tensor | None = None
        options = waypoint_options(cfg) if waypoints else None
        if options is not None:
            if archive_goals is None:
                raise ValueError(
                    "env.waypoints.enabled=true needs the exploration archive (pass "
                    "archive_goals, or set env.waypoints.enabled=false)"
                )
            self._plan(cfg, options, goal_model, archive_goals)

    def _plan(
        self,
        cfg: DictConfig,
        options: DictConfig,
        goal_model: GoalModel,
        archive_goals: torch.Tensor,
    ) -> None:
        follower = WaypointGoals(goal_model, options.reach_radius)
        self.waypoint_env = make_goal_env(
            cfg, goal_model, len(self.targets), *self.env_seeds, waypoints=follower
        )
        planner = make_planner(options, archive_goals)
        starts = self.base_env.reset()["achieved_goal"]
        # The planner, like the policy, knows the target only through its code.
        with torch.no_grad():
            decoded, _ = goal_model.decode(self.codes.to(goal_model.device))
        self.waypoints = planner.plan(starts, decoded.to(starts))
        follower.set_waypoints(self.waypoints)

    @property
    def base_env(self) -> EnvBase:
        return self.env.base_env

    @torch.no_grad()
    def __call__(self, actor: TensorDictModule, env_steps: int) -> tuple[EvalResult, TensorDict]:
        """Runs one episode per target; returns the metrics and the rollout ``[n, T]``."""
        return self._evaluate(self.env, actor, env_steps)

    @torch.no_grad()
    def follow_waypoints(
        self, actor: TensorDictModule, env_steps: int
    ) -> tuple[EvalResult, TensorDict]:
        """Like calling the evaluator, the actor following the planned waypoints."""
        if self.waypoint_env is None:
            raise ValueError("waypoints are not enabled (env.waypoints.enabled=false)")
        return self._evaluate(self.waypoint_env, actor, env_steps)

    def _evaluate(
        self, env: TransformedEnv, actor: TensorDictModule, env_steps: int
    ) -> tuple[EvalResult, TensorDict]:
        n = len(self.targets)
        # Only the code: the goal transform decodes "goal_state" from it, as in training.
        start = TensorDict({"goal": self.codes}, batch_size=[n])
        td = env.reset(start)
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            rollout = env.rollout(
                self.max_steps, actor, tensordict=td, auto_reset=False, break_when_any_done=False
            )
        distance = (rollout["next", "achieved_goal"] - self.targets[:, None]).norm(dim=-1)
        final = distance[:, -1]
        result = EvalResult(
            success=float((final <= self.threshold).float().mean()),
            final_distance_mean=float(final.mean()),
            final_distance_median=float(final.median()),
            sum_sq_error=float(distance.pow(2).sum(-1).mean()),
            n_targets=n,
            env_steps=int(env_steps),
        )
        return result, rollout
