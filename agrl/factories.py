"""Builds the parts a stage needs from its config groups: the env, the env with its goal
transform and policy inputs, and the archive planner."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import torch
from omegaconf import DictConfig, OmegaConf
from torchrl.envs import Compose, EnvBase, ObservationNorm, TransformedEnv

from agrl.envs import BatchedArmEnv, DiffDriveEnv
from agrl.modules import (
    ArchivePlanner,
    GoalModel,
    GoalSampler,
    GoalTransform,
    RobotFrameGoal,
    WaypointGoals,
)
from agrl.seeding import stream_seed

POLICY_GOAL = "policy_goal"  # the goal code as the actor and critics see it
ENV_CLASSES: dict[str, type[EnvBase]] = {"diffdrive": DiffDriveEnv, "arm": BatchedArmEnv}
# Entries of an env config that describe the stages' use of the env, not the env itself.
STAGE_KEYS = (
    "name",
    "cell",
    "uniform_states",
    "success_threshold",
    "robot_frame_goal",
    "robot_frame_scale",
    "train_start",
    "waypoints",
)


def plain(cfg: DictConfig | Mapping[str, Any]) -> dict[str, Any]:
    """A config node as plain Python containers (interpolations resolved)."""
    if isinstance(cfg, DictConfig):
        return OmegaConf.to_container(cfg, resolve=True)
    return dict(cfg)


def device_error(device: str) -> str | None:
    """Why the config's ``device`` cannot run on this machine, in one line; None when it can.

    Accepted are ``cpu``, ``cuda`` and ``cuda:N`` for a CUDA device this machine has.
    """
    try:
        parsed = torch.device(device)
    except (RuntimeError, TypeError):
        parsed = None
    if parsed is None or parsed.type not in ("cpu", "cuda"):
        return f"device={device!r}: expected cpu, cuda or cuda:N"
    if parsed.type == "cuda" and not torch.cuda.is_available():
        return f"device={device!r}: this machine has no CUDA device (use device=cpu)"
    if parsed.type == "cuda" and (parsed.index or 0) >= torch.cuda.device_count():
        return f"device={device!r}: this machine has {torch.cuda.device_count()} CUDA device(s)"
    return None


def available_device(device: str) -> str:
    """``device`` when this machine can run it, else ``"cpu"``: the files of a run trained on
    a GPU still load and act on a machine without one."""
    return "cpu" if device_error(device) is not None else device


def make_env(
    env_cfg: DictConfig | Mapping[str, Any],
    num_envs: int,
    device: str | torch.device = "cpu",
    seed: int | None = None,
) -> EnvBase:
    """The batched env of an ``env`` config group (``agrl/conf/env/*.yaml``).

    Raises:
        ValueError: unknown env name or option.
    """
    options = plain(env_cfg)
    name = options.get("name")
    if name not in ENV_CLASSES:
        raise ValueError(f"env.name={name!r} is not one of {sorted(ENV_CLASSES)}")
    kwargs = {k: v for k, v in options.items() if k not in STAGE_KEYS}
    try:
        env = ENV_CLASSES[name](num_envs=num_envs, device=device, **kwargs)
    except TypeError as error:
        raise ValueError(f"bad env option for {name}: {error}") from error
    if seed is not None:
        env.set_seed(seed)
    return env


def make_goal_env(
    cfg: DictConfig,
    goal_model: GoalModel,
    num_envs: int,
    env_seed: int,
    goal_seed: int,
    waypoints: WaypointGoals | None = None,
    sampler: GoalSampler | None = None,
) -> TransformedEnv:
    """The env of ``cfg`` with the goal transform of ``cfg.reward`` over ``goal_model`` (then
    ``waypoints``, when given, and, when ``env.robot_frame_goal``, the decoded goal in the
    robot frame in the observation). ``env_seed`` seeds the env (start states, random
    actions), ``goal_seed`` the goal transform's sampler: two independent streams. Training goals
    come from ``sampler`` (default: the goal model's prior)."""
    env = make_env(cfg.env, num_envs, cfg.device, seed=env_seed)
    goals = GoalTransform(
        goal_model,
        cfg.reward,
        seed=goal_seed,
        sigma2=cfg.reward_sigma2,
        threshold=cfg.learn.success_threshold,
        sampler=sampler,
    )
    transforms = [goals, *([waypoints] if waypoints is not None else []), _policy_goal(goal_model)]
    if cfg.env.get("robot_frame_goal", False):
        # In the heading frame of envs that declare a pose with a heading (the mobile robot);
        # elsewhere the plain offset in goal features (the arm's joint-space error).
        heading = getattr(env, "heading_pose_key", None)
        transforms.append(
            RobotFrameGoal(
                scale=cfg.env.get("robot_frame_scale", 600.0),
                pose_key=heading or "achieved_goal",
                rotate=heading is not None,
            )
        )
    return TransformedEnv(env, Compose(*transforms))


def make_stage_goal_env(
    cfg: DictConfig,
    goal_model: GoalModel,
    num_envs: int,
    stage: str,
    sampler: GoalSampler | None = None,
) -> TransformedEnv:
    """:func:`make_goal_env` with the env and the goal sampler seeded from ``stage``'s
    ``"env"`` and ``"goals"`` streams of the run's seed (:mod:`agrl.seeding`)."""
    return make_goal_env(
        cfg,
        goal_model,
        num_envs,
        env_seed=stream_seed(cfg.seed, stage, "env"),
        goal_seed=stream_seed(cfg.seed, stage, "goals"),
        sampler=sampler,
    )


def _policy_goal(goal_model: GoalModel) -> ObservationNorm:
    """``"goal"`` standardised as ``POLICY_GOAL`` for the networks: raw targets (the identity
    model's codes, e.g. pixels) in the goal model's normalised space, other codes unchanged."""
    zeros = torch.zeros(goal_model.code_dim, device=goal_model.device)
    if goal_model.kind == "joint":
        offset = goal_model.normalize(zeros)
        scale = 1.0 / (goal_model.normalize(zeros + 1.0) - offset)
        loc = -offset * scale
    else:
        loc, scale = zeros, zeros + 1.0
    return ObservationNorm(
        loc=loc, scale=scale, in_keys=["goal"], out_keys=[POLICY_GOAL], standard_normal=True
    )


def waypoint_options(cfg: DictConfig) -> DictConfig | None:
    """The env's waypoint-evaluation settings (``env.waypoints``) when enabled, else None."""
    options = cfg.env.get("waypoints")
    return options if options is not None and options.enabled else None


def make_planner(options: DictConfig, archive_goals: torch.Tensor) -> ArchivePlanner:
    """The planner of the env's waypoint settings (``env.waypoints``) over the archive."""
    return ArchivePlanner(
        archive_goals,
        options.link_radius,
        options.spacing,
        clearance_radius=options.clearance_radius,
        clearance_weight=options.clearance_weight,
    )
