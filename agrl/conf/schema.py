"""The schema of agrl's config: every key's type, allowed values and bounds, in one place.

Each config group has a dataclass here (the env and goal-space groups one per kind); a field's
type says what the key holds (``Literal[...]`` for a choice, built from the same constants
the code dispatches on) and its ``metadata`` its bounds: ``ge``/``gt``/``le``/``lt`` for the
value, ``items_ge`` for every item of a list. :func:`config_errors` checks a composed config
against it before any stage runs, so a bad value fails at once with the key the user typed,
its value and what is allowed, never after an hour of exploration or deep in torch. A key
the schema does not know is an error too, so the schema cannot fall behind the YAML files.

Example:
    >>> from hydra import compose, initialize_config_module
    >>> from agrl.conf.schema import config_errors
    >>> with initialize_config_module("agrl.conf", version_base=None):
    ...     cfg = compose("config", overrides=["learn.env_steps=-100", "learn.her_ratio=2"])
    >>> for error in config_errors(cfg):
    ...     print(error)
    learn.env_steps=-100: expected an integer >= 1
    learn.her_ratio=2: expected a number in [0, 1]
"""

from __future__ import annotations

import dataclasses
import types
import typing
from dataclasses import dataclass, field
from typing import Any, Literal, Union

from omegaconf import DictConfig, OmegaConf

from agrl.distill import TEACHER_CHOICES
from agrl.envs import ACTION_MODES
from agrl.learn import START_CHOICES
from agrl.modules import GOAL_SAMPLERS
from agrl.modules.explore.selectors import SELECTORS
from agrl.modules.goals.gaussian_mlp import ACTIVATIONS
from agrl.modules.learn.goal_transform import REWARDS
from agrl.modules.learn.td3_update import LOSS_FUNCTIONS

HER_STRATEGIES = ("future", "final", "episode", "random")


def _bounded(default: Any = dataclasses.MISSING, **bounds: float) -> Any:
    """A field with bounds (``ge``, ``gt``, ``le``, ``lt``, ``items_ge``) in its metadata."""
    if isinstance(default, list):
        return field(default_factory=lambda: list(default), metadata=bounds)
    return field(default=default, metadata=bounds)


# The fields' defaults are never used (the YAML files hold the defaults); dataclasses just
# need one for each field that follows a defaulted field.


@dataclass
class CellConfig:
    kind: Literal["distance", "grid"]
    threshold: float | None = _bounded(None, gt=0)
    cell_size: float | None = _bounded(None, gt=0)


@dataclass
class WaypointsConfig:
    enabled: bool
    link_radius: float = _bounded(1.0, gt=0)
    spacing: float = _bounded(1.0, gt=0)
    reach_radius: float = _bounded(1.0, gt=0)
    clearance_radius: float = _bounded(1.0, gt=0)
    clearance_weight: float = _bounded(0.0, ge=0)


@dataclass
class _EnvStageConfig:
    """The entries of an env config that say how the stages use the env."""

    cell: CellConfig
    uniform_states: int = _bounded(1, ge=1)
    success_threshold: float = _bounded(1.0, gt=0)
    robot_frame_goal: bool = False
    robot_frame_scale: float = _bounded(1.0, gt=0)
    train_start: Literal[START_CHOICES] = "fixed"
    waypoints: WaypointsConfig | None = None


@dataclass
class DiffDriveConfig(_EnvStageConfig):
    name: Literal["diffdrive"] = "diffdrive"
    map: str = "dots"
    start: list[float] = _bounded([0.0, 0.0, 0.0])
    max_steps: int = _bounded(1, ge=1)
    substeps: int = _bounded(1, ge=1)
    robot_radius: float = _bounded(1.0, gt=0)
    wheel_separation: float = _bounded(1.0, gt=0)
    max_wheel_speed: float = _bounded(1.0, gt=0, le=5)
    action: Literal[ACTION_MODES] = "wheels"
    lasers: int = _bounded(0, ge=0)
    laser_fov: float = _bounded(1.0, gt=0, le=360)
    laser_range: float = _bounded(1.0, gt=0)


@dataclass
class ArmConfig(_EnvStageConfig):
    name: Literal["arm"] = "arm"
    max_steps: int = _bounded(1, ge=1)
    capsule_height: float = _bounded(1.0, gt=0)
    capsule_radius: float = _bounded(1.0, gt=0)
    orientation_tolerance: float = _bounded(1.0, gt=0)
    num_threads: int = _bounded(0, ge=0)


@dataclass
class GoExploreConfig:
    kind: Literal["go_explore"]
    cell: CellConfig
    env_steps: int = _bounded(1, ge=1)
    num_envs: int = _bounded(1, ge=1)
    explore_steps: int = _bounded(1, ge=1)
    repeat_action_prob: float = _bounded(0.0, ge=0, lt=1)
    selection: Literal[tuple(SELECTORS)] = "frontier"


@dataclass
class UniformConfig:
    kind: Literal["uniform"]
    cell: CellConfig
    num_states: int = _bounded(1, ge=1)
    num_envs: int = _bounded(1, ge=1)


@dataclass
class TrainConfig:
    epochs: int = _bounded(0, ge=0)
    batch_size: int = _bounded(1, ge=1)
    lr: float = _bounded(1.0, gt=0)


@dataclass
class _NetworksConfig:
    """The encoder's and decoder's settings, common to the VAE and the VQ-VAE."""

    hidden_sizes: list[int] = _bounded([], items_ge=1)
    activation: Literal[tuple(ACTIVATIONS)] = "relu"
    decoder_log_var_clamp: list[float] | None = None
    normalize: bool = True


@dataclass
class VAEModelConfig(_NetworksConfig):
    latent_dim: int = _bounded(1, ge=1)


@dataclass
class VAELossConfig:
    beta: float = _bounded(0.0, ge=0)
    reconstruction: Literal["gaussian_nll", "mse"] = "gaussian_nll"
    reduction: Literal["sum", "mean"] = "sum"


@dataclass
class VAEConfig:
    kind: Literal["vae"]
    model: VAEModelConfig
    loss: VAELossConfig
    train: TrainConfig


@dataclass
class VQVAEModelConfig(_NetworksConfig):
    num_codes: int = _bounded(1, ge=1)
    embedding_dim: int = _bounded(1, ge=1)


@dataclass
class VQVAELossConfig:
    commitment: float = _bounded(0.0, ge=0)
    reconstruction: Literal["gaussian_nll", "mse"] = "mse"
    reduction: Literal["sum", "mean"] = "mean"
    restart_dead_codes: bool = True


@dataclass
class VQVAEConfig:
    kind: Literal["vqvae"]
    model: VQVAEModelConfig
    loss: VQVAELossConfig
    train: TrainConfig


@dataclass
class JointModelConfig:
    low: list[float] | None = None
    high: list[float] | None = None
    log_var: float = 0.0
    normalize: bool = True


@dataclass
class JointTrainConfig:
    epochs: int = _bounded(0, ge=0)


@dataclass
class JointConfig:
    kind: Literal["joint"]
    model: JointModelConfig
    train: JointTrainConfig


@dataclass
class LearnConfig:
    env_steps: int = _bounded(1, ge=1)
    num_envs: int = _bounded(1, ge=1)
    goals: Literal[GOAL_SAMPLERS] = "prior"
    start: Literal[START_CHOICES] = "fixed"
    warmup_frames: int = _bounded(0, ge=0)
    updates_per_step: float = _bounded(0.0, ge=0)
    batch_size: int = _bounded(1, ge=1)
    buffer_size: int = _bounded(1, ge=1)
    her: bool = False
    her_ratio: float = _bounded(0.0, ge=0, le=1)
    her_strategy: Literal[HER_STRATEGIES] = "future"
    guide_fraction: float = _bounded(0.0, ge=0, le=1)
    sigma2_decay: float = _bounded(1.0, gt=0, le=1)
    sigma2_decay_episodes: int = _bounded(1, ge=1)
    gamma: float = _bounded(0.0, ge=0, le=1)
    tau: float = _bounded(1.0, gt=0, le=1)
    policy_noise: float = _bounded(0.0, ge=0)
    noise_clip: float = _bounded(0.0, ge=0)
    policy_delay: int = _bounded(1, ge=1)
    loss_function: Literal[LOSS_FUNCTIONS] = "l2"
    actor_lr: float = _bounded(1.0, gt=0)
    critic_lr: float = _bounded(1.0, gt=0)
    exploration_sigma: float = _bounded(0.0, ge=0)
    exploration_sigma_end: float = _bounded(0.0, ge=0)
    actor_hidden: list[int] = _bounded([], items_ge=1)
    critic_hidden: list[int] = _bounded([], items_ge=1)
    eval_every: int = _bounded(1, ge=1)
    eval_targets: int = _bounded(1, ge=1)
    eval_seed: int = _bounded(0, ge=0)
    success_threshold: float = _bounded(1.0, gt=0)
    checkpoint_every: int = _bounded(1, ge=1)


@dataclass
class DistillConfig:
    iterations: int = _bounded(1, ge=1)
    num_envs: int = _bounded(1, ge=1)
    beta_decay: float = _bounded(0.0, ge=0, le=1)
    steps_per_iteration: int = _bounded(0, ge=0)
    batch_size: int = _bounded(1, ge=1)
    lr: float = _bounded(1.0, gt=0)
    hidden: list[int] = _bounded([], items_ge=1)
    target_clip: float = _bounded(1.0, gt=0)
    teacher: Literal[TEACHER_CHOICES] = "replan"
    replan_distance: float = _bounded(1.0, gt=0)
    start: Literal[START_CHOICES] = "fixed"


@dataclass
class LoggerConfig:
    backend: Literal["csv", "wandb", "none"]
    project: str | None = None
    offline: bool | None = None


@dataclass
class Config:
    """The composed config (``agrl/conf/config.yaml`` with its groups)."""

    env: DiffDriveConfig | ArmConfig  # a union: the member is chosen by UNIONS' key
    explore: GoExploreConfig | UniformConfig
    goal_space: VAEConfig | VQVAEConfig | JointConfig
    learn: LearnConfig
    distill: DistillConfig
    logger: LoggerConfig
    reward: Literal[REWARDS] = "mse"
    reward_sigma2: float = _bounded(1.0, gt=0)
    recipe: str = "adhoc"
    label: str = ""
    seed: int = _bounded(0, ge=0)
    run_stages: list[str] = _bounded([])
    device: str = "cpu"
    threads: int | None = _bounded(None, ge=1)
    run_dir: str = ""
    resume: bool = False
    cache: bool = True
    cache_dir: str = ""


# The key that says which member of a union a group's value is.
UNIONS = {"env": "name", "explore": "kind", "goal_space": "kind"}

_KINDS = {int: "an integer", float: "a number", bool: "true or false", str: "a string"}


def _is_dataclass_type(kind: Any) -> bool:
    return isinstance(kind, type) and dataclasses.is_dataclass(kind)


def _describe(kind: Any, bounds: dict[str, float]) -> str:
    """What a value of ``kind`` within ``bounds`` must be, in words."""
    if typing.get_origin(kind) is Literal:
        return "one of " + ", ".join(map(str, typing.get_args(kind)))
    if typing.get_origin(kind) is list:
        (item,) = typing.get_args(kind)
        low = f" >= {bounds['items_ge']:g}" if "items_ge" in bounds else ""
        return (
            f"a list of {_KINDS.get(item, 'values').removeprefix('an ').removeprefix('a ')}s{low}"
        )
    text = _KINDS.get(kind, str(kind))
    low = ("[", bounds["ge"]) if "ge" in bounds else ("(", bounds["gt"]) if "gt" in bounds else None
    high = (
        ("]", bounds["le"]) if "le" in bounds else (")", bounds["lt"]) if "lt" in bounds else None
    )
    if low and high:
        return f"{text} in {low[0]}{low[1]:g}, {high[1]:g}{high[0]}"
    if low:
        return f"{text} {'>=' if low[0] == '[' else '>'} {low[1]:g}"
    if high:
        return f"{text} {'<=' if high[0] == ']' else '<'} {high[1]:g}"
    return text


def _fits(kind: Any, value: Any, bounds: dict[str, float]) -> bool:
    if typing.get_origin(kind) is Literal:
        return value in typing.get_args(kind)
    if typing.get_origin(kind) is list:
        (item,) = typing.get_args(kind)
        items = {k.removeprefix("items_"): v for k, v in bounds.items() if k.startswith("items_")}
        return isinstance(value, list) and all(_fits(item, v, items) for v in value)
    if kind is float:
        ok = isinstance(value, int | float) and not isinstance(value, bool)
    elif kind is int:
        ok = isinstance(value, int) and not isinstance(value, bool)
    else:
        ok = isinstance(value, kind)
    if not ok:
        return False
    return (
        value >= bounds.get("ge", value)
        and value <= bounds.get("le", value)
        and ("gt" not in bounds or value > bounds["gt"])
        and ("lt" not in bounds or value < bounds["lt"])
    )


def _check(schema: type, values: dict[str, Any], prefix: str, errors: list[str]) -> None:
    hints = typing.get_type_hints(schema)
    fields = {f.name: f for f in dataclasses.fields(schema)}
    for key, value in values.items():
        path = f"{prefix}{key}"
        if key not in fields:
            group = prefix.rstrip(".") or "the config"
            errors.append(f"{path}: unknown key: {group} has no setting {key!r} (agrl run --help)")
            continue
        kind, bounds = hints[key], dict(fields[key].metadata)
        args = typing.get_args(kind)
        if typing.get_origin(kind) in (Union, types.UnionType) and type(None) in args:
            if value is None:
                continue
            (kind,) = [a for a in args if a is not type(None)]
        if typing.get_origin(kind) in (Union, types.UnionType):
            members = {typing.get_type_hints(m)[UNIONS[key]]: m for m in args}
            discriminator = values[key].get(UNIONS[key]) if isinstance(value, dict) else None
            member = next(
                (m for k, m in members.items() if discriminator in typing.get_args(k)), None
            )
            if member is None:
                allowed = ", ".join(a for k in members for a in typing.get_args(k))
                errors.append(f"{path}.{UNIONS[key]}={discriminator!r}: expected one of {allowed}")
                continue
            kind = member
        if _is_dataclass_type(kind):
            if isinstance(value, dict):
                _check(kind, value, f"{path}.", errors)
            else:
                errors.append(f"{path}={value!r}: expected a group of settings")
        elif not _fits(kind, value, bounds):
            errors.append(f"{path}={value!r}: expected {_describe(kind, bounds)}")


def config_errors(cfg: DictConfig) -> list[str]:
    """Every ``key=value`` of the composed ``cfg`` that the schema refuses (resolved first),
    each as one line naming the key, the value and what is allowed."""
    errors: list[str] = []
    _check(Config, OmegaConf.to_container(cfg, resolve=True), "", errors)
    return errors
