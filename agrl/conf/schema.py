"""The schema of agrl's config: every key's type, allowed values and bounds, in one place.

Each config group has a dataclass here (the env, explore, goal-space and logger groups one per
kind), registered in Hydra's ConfigStore as ``<group>/base_<kind>``; each group's YAML file
lists its schema first in its defaults (``- base_td3``, then ``- _self_``), and
``config.yaml`` lists ``base_config``. Hydra then checks every value's type as it composes the
config, and refuses a key the schema does not know, so the schema cannot fall behind the YAML
files. A field's ``metadata`` holds what a type cannot say: ``choices`` for a string (built
from the same constants the code dispatches on), bounds ``ge``/``gt``/``le``/``lt`` for a
number and ``items_ge`` for every item of a list. :func:`config_errors` checks those on the
composed config before any stage runs, and the nodes whose keys depend on a choice (a group
of the main config by its kind, the archive's cell rule), which it checks as the member the
choice names. A bad value thus fails at once with the key the user typed, its value and what
is allowed (:func:`error_line` says Hydra's refusals in the same words), never after an hour
of exploration or deep in torch.

Choices are strings, not Enums that Hydra would check: the values reach artifacts, such as
the goal model's arguments in ``goal_model.pt``, which loads with ``weights_only=True``.

Example:
    >>> from hydra import compose, initialize_config_module
    >>> from agrl.conf.schema import config_errors
    >>> with initialize_config_module("agrl.conf", version_base=None):
    ...     cfg = compose("config", overrides=["learn.env_steps=-100", "learn.her_ratio=2"])
    >>> for error in config_errors(cfg):
    ...     print(error)
    learn.env_steps=-100: expected an integer >= 1
    learn.her_ratio=2.0: expected a number in [0, 1]
"""

from __future__ import annotations

import dataclasses
import types
import typing
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any, Union

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, DictConfig, OmegaConf
from omegaconf.errors import (
    ConfigAttributeError,
    ConfigKeyError,
    OmegaConfBaseException,
    ValidationError,
)

from agrl.distill import TEACHER_CHOICES
from agrl.envs import ACTION_MODES
from agrl.learn import START_CHOICES
from agrl.loggers import BACKENDS
from agrl.modules import GOAL_SAMPLERS
from agrl.modules.explore.selectors import SELECTORS
from agrl.modules.goals.gaussian_mlp import ACTIVATIONS
from agrl.modules.learn.actor_critic import CRITICS
from agrl.modules.learn.geodesic import GEODESIC_MODES
from agrl.modules.learn.goal_transform import REWARDS
from agrl.modules.learn.td3_update import LOSS_FUNCTIONS

HER_STRATEGIES = ("future", "final", "episode", "random")
CELL_KINDS = ("distance", "grid")


def _choice(values: Iterable[str]) -> Any:
    """A string that must be one of ``values`` (in its metadata)."""
    return field(default=MISSING, metadata={"choices": tuple(values)})


def _bounded(**bounds: float) -> Any:
    """A field with bounds (``ge``, ``gt``, ``le``, ``lt``, ``items_ge``) in its metadata; no
    default (the YAML files hold the defaults)."""
    return field(default=MISSING, metadata=bounds)


def _group(schema: type) -> Any:
    """A group's node: untyped in its parent, for its file lists its schema (Hydra checks it
    there), and checked as ``schema`` by :func:`config_errors`."""
    return field(default=MISSING, metadata={"schema": schema})


def _union(key: str, members: dict[str, type]) -> Any:
    """A node whose schema is the member that its ``key`` names: untyped in its parent (a
    group's file lists its own) and checked as that member by :func:`config_errors`."""
    return field(default=MISSING, metadata={"union": (key, members)})


@dataclass
class CellConfig:
    kind: str = _choice(CELL_KINDS)
    threshold: float | None = _bounded(gt=0)
    cell_size: float | None = _bounded(gt=0)


# Untyped for Hydra: each file holds its kind's keys only (threshold or cell_size).
CELL = {kind: CellConfig for kind in CELL_KINDS}


@dataclass
class WaypointsConfig:
    enabled: bool = MISSING
    link_radius: float = _bounded(gt=0)
    spacing: float = _bounded(gt=0)
    reach_radius: float = _bounded(gt=0)
    clearance_radius: float = _bounded(gt=0)
    clearance_weight: float = _bounded(ge=0)


@dataclass
class _EnvStageConfig:
    """The entries of an env config that say how the stages use the env."""

    cell: Any = _union("kind", CELL)
    uniform_states: int = _bounded(ge=1)
    success_threshold: float = _bounded(gt=0)
    robot_frame_goal: bool = MISSING
    robot_frame_scale: float = _bounded(gt=0)
    train_start: str = _choice(START_CHOICES)


# A member's fields follow its bases' in reverse order: an env's own arguments come first, as
# in its files.
@dataclass
class _DiffDriveArguments:
    name: str = _choice(("diffdrive",))
    map: str = MISSING
    start: list[float] = MISSING
    max_steps: int = _bounded(ge=1)
    substeps: int = _bounded(ge=1)
    robot_radius: float = _bounded(gt=0)
    wheel_separation: float = _bounded(gt=0)
    max_wheel_speed: float = _bounded(gt=0, le=5)
    action: str = _choice(ACTION_MODES)
    sticky_walls: bool = MISSING
    lasers: int = _bounded(ge=0)
    laser_fov: float = _bounded(gt=0, le=360)
    laser_range: float = _bounded(gt=0)


@dataclass
class DiffDriveConfig(_EnvStageConfig, _DiffDriveArguments):
    waypoints: WaypointsConfig | None = MISSING


@dataclass
class _ArmArguments:
    name: str = _choice(("arm",))
    max_steps: int = _bounded(ge=1)
    capsule_height: float = _bounded(gt=0)
    capsule_radius: float = _bounded(gt=0)
    orientation_tolerance: float = _bounded(gt=0)
    num_threads: int = _bounded(ge=0)


@dataclass
class ArmConfig(_EnvStageConfig, _ArmArguments):
    pass


@dataclass
class GoExploreConfig:
    kind: str = _choice(("go_explore",))
    env_steps: int = _bounded(ge=1)
    num_envs: int = _bounded(ge=1)
    explore_steps: int = _bounded(ge=1)
    repeat_action_prob: float = _bounded(ge=0, lt=1)
    selection: str = _choice(SELECTORS)
    cell: Any = _union("kind", CELL)


@dataclass
class UniformConfig:
    kind: str = _choice(("uniform",))
    num_states: int = _bounded(ge=1)
    num_envs: int = _bounded(ge=1)
    cell: Any = _union("kind", CELL)


@dataclass
class TrainConfig:
    epochs: int = _bounded(ge=0)
    batch_size: int = _bounded(ge=1)
    lr: float = _bounded(gt=0)


@dataclass
class _NetworksConfig:
    """The encoder's and decoder's settings, common to the VAE and the VQ-VAE."""

    hidden_sizes: list[int] = _bounded(items_ge=1)
    activation: str = _choice(ACTIVATIONS)
    decoder_log_var_clamp: list[float] | None = MISSING
    normalize: bool = MISSING


@dataclass
class _VAECode:
    latent_dim: int = _bounded(ge=1)


@dataclass
class VAEModelConfig(_NetworksConfig, _VAECode):
    pass


@dataclass
class VAELossConfig:
    beta: float = _bounded(ge=0)
    reconstruction: str = _choice(("gaussian_nll", "mse"))
    reduction: str = _choice(("sum", "mean"))


@dataclass
class VAEConfig:
    kind: str = _choice(("vae",))
    model: VAEModelConfig = MISSING
    loss: VAELossConfig = MISSING
    train: TrainConfig = MISSING


@dataclass
class _VQVAECodes:
    num_codes: int = _bounded(ge=1)
    embedding_dim: int = _bounded(ge=1)


@dataclass
class VQVAEModelConfig(_NetworksConfig, _VQVAECodes):
    pass


@dataclass
class VQVAELossConfig:
    commitment: float = _bounded(ge=0)
    reconstruction: str = _choice(("gaussian_nll", "mse"))
    reduction: str = _choice(("sum", "mean"))
    restart_dead_codes: bool = MISSING


@dataclass
class VQVAEConfig:
    kind: str = _choice(("vqvae",))
    model: VQVAEModelConfig = MISSING
    loss: VQVAELossConfig = MISSING
    train: TrainConfig = MISSING


@dataclass
class JointModelConfig:
    low: list[float] | None = MISSING
    high: list[float] | None = MISSING
    log_var: float = MISSING
    normalize: bool = MISSING


@dataclass
class JointTrainConfig:
    epochs: int = _bounded(ge=0)


@dataclass
class JointConfig:
    kind: str = _choice(("joint",))
    model: JointModelConfig = MISSING
    train: JointTrainConfig = MISSING


@dataclass
class LearnConfig:
    env_steps: int = _bounded(ge=1)
    num_envs: int = _bounded(ge=1)
    goals: str = _choice(GOAL_SAMPLERS)
    start: str = _choice(START_CHOICES)
    fixed_start_fraction: float = _bounded(ge=0, lt=1)
    noiseless_fraction: float = _bounded(ge=0, le=1)
    warmup_frames: int = _bounded(ge=0)
    updates_per_step: float = _bounded(ge=0)
    batch_size: int = _bounded(ge=1)
    buffer_size: int = _bounded(ge=1)
    her: bool = MISSING
    her_ratio: float = _bounded(ge=0, le=1)
    her_strategy: str = _choice(HER_STRATEGIES)
    guide_fraction: float = _bounded(ge=0, le=1)
    sigma2_decay: float = _bounded(gt=0, le=1)
    sigma2_decay_episodes: int = _bounded(ge=1)
    n_step: int = _bounded(ge=1)
    geodesic: str = _choice(GEODESIC_MODES)
    geodesic_scale: float = _bounded(gt=0)
    heuristic_lambda: float = _bounded(ge=0, le=1)
    gamma: float = _bounded(ge=0, le=1)
    tau: float = _bounded(gt=0, le=1)
    policy_noise: float = _bounded(ge=0)
    noise_clip: float = _bounded(ge=0)
    policy_delay: int = _bounded(ge=1)
    loss_function: str = _choice(LOSS_FUNCTIONS)
    actor_lr: float = _bounded(gt=0)
    actor_lr_end: float | None = _bounded(gt=0)
    critic_lr: float = _bounded(gt=0)
    exploration_sigma: float = _bounded(ge=0)
    exploration_sigma_end: float = _bounded(ge=0)
    actor_hidden: list[int] = _bounded(items_ge=1)
    critic_hidden: list[int] = _bounded(items_ge=1)
    critic: str = _choice(CRITICS)
    critic_embedding: int = _bounded(ge=1)
    critic_layer_norm: bool = MISSING
    critic_geodesic: bool = MISSING
    greedy_actor_weight: float = _bounded(ge=0)
    greedy_actor_candidates: int = _bounded(ge=1)
    greedy_actor_states: int = _bounded(ge=1)
    greedy_actor_noiseless_weight: float = _bounded(ge=0)
    greedy_actor_noiseless_states: int = _bounded(ge=1)
    actor_average: float = _bounded(ge=0, lt=1)
    eval_every: int = _bounded(ge=1)
    eval_targets: int = _bounded(ge=1)
    eval_seed: int = _bounded(ge=0)
    success_threshold: float = _bounded(gt=0)
    checkpoint_every: int = _bounded(ge=1)
    select_every: int = _bounded(ge=0)
    select_seed: int = _bounded(ge=0)
    final_actor_steps: int = _bounded(ge=0)
    final_validate_every: int = _bounded(ge=1)


@dataclass
class DistillConfig:
    iterations: int = _bounded(ge=1)
    num_envs: int = _bounded(ge=1)
    beta_decay: float = _bounded(ge=0, le=1)
    steps_per_iteration: int = _bounded(ge=0)
    batch_size: int = _bounded(ge=1)
    lr: float = _bounded(gt=0)
    hidden: list[int] = _bounded(items_ge=1)
    target_clip: float = _bounded(gt=0)
    teacher: str = _choice(TEACHER_CHOICES)
    replan_distance: float = _bounded(gt=0)
    start: str = _choice(START_CHOICES)


@dataclass
class LoggerConfig:
    backend: str = _choice(BACKENDS)


@dataclass
class WandbLoggerConfig(LoggerConfig):
    project: str | None = MISSING
    offline: bool | None = MISSING


@dataclass
class Config:
    """The composed config (``agrl/conf/config.yaml`` with its groups)."""

    reward: str = _choice(REWARDS)
    env: Any = _union("name", {"diffdrive": DiffDriveConfig, "arm": ArmConfig})
    explore: Any = _union("kind", {"go_explore": GoExploreConfig, "uniform": UniformConfig})
    goal_space: Any = _union("kind", {"vae": VAEConfig, "vqvae": VQVAEConfig, "joint": JointConfig})
    learn: Any = _group(LearnConfig)
    distill: Any = _group(DistillConfig)
    logger: Any = _union(
        "backend", {"csv": LoggerConfig, "wandb": WandbLoggerConfig, "none": LoggerConfig}
    )
    reward_sigma2: float = _bounded(gt=0)
    recipe: str = MISSING
    label: str = MISSING
    seed: int = _bounded(ge=0)
    run_stages: list[str] = MISSING
    device: str = MISSING
    threads: int | None = _bounded(ge=1)
    run_dir: str = MISSING
    resume: bool = MISSING
    cache: bool = MISSING
    cache_dir: str = MISSING


# (group, name) -> schema; each of the group's files lists it first in its defaults.
SCHEMAS: dict[tuple[str | None, str], type] = {
    (None, "base_config"): Config,
    ("env", "base_diffdrive"): DiffDriveConfig,
    ("env", "base_arm"): ArmConfig,
    ("explore", "base_go_explore"): GoExploreConfig,
    ("explore", "base_uniform"): UniformConfig,
    ("goal_space", "base_vae"): VAEConfig,
    ("goal_space", "base_vqvae"): VQVAEConfig,
    ("goal_space", "base_joint"): JointConfig,
    ("learn", "base_td3"): LearnConfig,
    ("distill", "base_dagger"): DistillConfig,
    ("logger", "base_logger"): LoggerConfig,
    ("logger", "base_wandb"): WandbLoggerConfig,
}


def register_schemas() -> None:
    """Stores every schema of :data:`SCHEMAS` in Hydra's ConfigStore (idempotent)."""
    store = ConfigStore.instance()
    for (group, name), schema in SCHEMAS.items():
        store.store(group=group, name=name, node=schema)


_KINDS = {int: "an integer", float: "a number", bool: "true or false", str: "a string"}


def _is_dataclass_type(kind: Any) -> bool:
    return isinstance(kind, type) and dataclasses.is_dataclass(kind)


def _describe(kind: Any, bounds: dict[str, Any]) -> str:
    """What a value of ``kind`` within ``bounds`` (or among its ``choices``) must be, in words."""
    if "choices" in bounds:
        return "one of " + ", ".join(bounds["choices"])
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


def _fits(kind: Any, value: Any, bounds: dict[str, Any]) -> bool:
    if "choices" in bounds:
        return value in bounds["choices"]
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


def _without_none(kind: Any) -> Any:
    """``X`` of ``X | None``; ``None`` for any other type."""
    args = typing.get_args(kind)
    if typing.get_origin(kind) in (Union, types.UnionType) and type(None) in args:
        (kind,) = [a for a in args if a is not type(None)]
        return kind
    return None


def _check(schema: type, values: dict[str, Any], prefix: str, errors: list[str]) -> None:
    hints = typing.get_type_hints(schema)
    fields = {f.name: f for f in dataclasses.fields(schema)}
    for key, value in values.items():
        path = f"{prefix}{key}"
        if key not in fields:
            errors.append(_unknown_key(path))
            continue
        kind, bounds = hints[key], dict(fields[key].metadata)
        kind = bounds.pop("schema", kind)
        if "union" in bounds:
            discriminator, members = bounds.pop("union")
            choice = value.get(discriminator) if isinstance(value, dict) else None
            if choice not in members:
                allowed = ", ".join(members)
                errors.append(f"{path}.{discriminator}={choice!r}: expected one of {allowed}")
                continue
            kind = members[choice]
        optional = _without_none(kind)
        if optional is not None:
            if value is None:
                continue
            kind = optional
        if _is_dataclass_type(kind):
            if isinstance(value, dict):
                _check(kind, value, f"{path}.", errors)
            else:
                errors.append(f"{path}={value!r}: expected a group of settings")
        elif not _fits(kind, value, bounds):
            errors.append(f"{path}={value!r}: expected {_describe(kind, bounds)}")


def _unknown_key(path: str) -> str:
    group, _, key = path.rpartition(".")
    return f"{path}: unknown key: {group or 'the config'} has no setting {key!r} (agrl run --help)"


def config_errors(cfg: DictConfig) -> list[str]:
    """Every ``key=value`` of the composed ``cfg`` that the schema refuses (resolved first),
    each as one line naming the key, the value and what is allowed."""
    errors: list[str] = []
    _check(Config, OmegaConf.to_container(cfg, resolve=True), "", errors)
    return errors


def _refusal(cause: OmegaConfBaseException) -> str:
    """OmegaConf's refusal of one key, in the words of :func:`config_errors`."""
    schema = cause.object_type
    if isinstance(cause, ConfigKeyError | ConfigAttributeError):
        return _unknown_key(cause.full_key)
    if isinstance(cause, ValidationError) and _is_dataclass_type(schema):
        fields = {f.name: f for f in dataclasses.fields(schema)}
        if cause.key in fields:
            kind = typing.get_type_hints(schema)[cause.key]
            expected = _describe(_without_none(kind) or kind, dict(fields[cause.key].metadata))
            return f"{cause.full_key}={cause.value!r}: expected {expected}"
    return f"{cause.full_key}: {cause.msg.splitlines()[0]}"  # a list's item, say


def error_line(error: Exception) -> str:
    """Hydra's refusal to compose the config, in one line: for a value that a schema's type or
    choices exclude, or a key it does not know, the words of :func:`config_errors`, after the
    file that set it when one did (``In 'experiment/arm': ...``).

    Args:
        error: what Hydra raised; its OmegaConf cause, when there is one, names the key.
    """
    cause = error if isinstance(error, OmegaConfBaseException) else error.__cause__
    cause = cause or error.__context__
    if not isinstance(cause, OmegaConfBaseException) or not cause.full_key:
        return " ".join(str(error).split())
    message = str(error)
    where = message.split(": ", 1)[0] + ": " if message.startswith("In '") else ""
    return where + _refusal(cause)


register_schemas()
