"""Builds the parts a stage needs from its config groups."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import torch
from omegaconf import DictConfig, OmegaConf
from torchrl.envs import EnvBase

from agrl.envs import BatchedArmEnv, DiffDriveEnv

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
