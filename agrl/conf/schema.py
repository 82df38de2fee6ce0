"""The schema of agrl's config: every key's type, allowed values, bounds and description, in
one place (``docs/configuration.md`` is generated from it: ``python -m agrl.conf.reference``).

Each config group has a dataclass here (the env, explore, goal-space and logger groups one per
kind), registered in Hydra's ConfigStore as ``<group>/base_<kind>``; each group's YAML file
lists its schema first in its defaults (``- base_td3``, then ``- _self_``), and
``config.yaml`` lists ``base_config``. Hydra then checks every value's type as it composes the
config, and refuses a key the schema does not know, so the schema cannot fall behind the YAML
files. A field's ``metadata`` holds what a type cannot say: ``choices`` for a string (built
from the same constants the code dispatches on), bounds ``ge``/``gt``/``le``/``lt`` for a
number, ``items_ge`` for every item of a list, and ``help``, what the key does (a † marks
what is not the paper's). A lever that is not the paper's is a node, null when off and its
own settings when on, whose defaults are here (:func:`with_lever_defaults` fills them in).
:func:`config_errors` checks the values on the composed config before any stage runs, the
nodes whose keys depend on a choice (a group of the main config by its kind, the archive's
cell rule) as the member the choice names, and then the rules between keys
(:func:`rule_errors`). A bad value thus fails at once with the key the user typed, its value
and what is allowed (:func:`error_line` says Hydra's refusals in the same words), never
after an hour of exploration or deep in torch.

Choices are strings, not Enums that Hydra would check: the values reach artifacts, such as
the goal model's arguments in ``goal_model.pt``, which loads with ``weights_only=True``.

Example:
    >>> from hydra import compose, initialize_config_module
    >>> from agrl.conf.schema import config_errors, with_lever_defaults
    >>> with initialize_config_module("agrl.conf", version_base=None):
    ...     cfg = compose("config", overrides=["learn.env_steps=-100", "learn.her={ratio:2}"])
    >>> for error in config_errors(with_lever_defaults(cfg)):
    ...     print(error)
    learn.env_steps=-100: expected an integer >= 1
    learn.her.ratio=2: expected a number in [0, 1]
"""

from __future__ import annotations

import dataclasses
import types
import typing
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any, Union

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, DictConfig, OmegaConf, open_dict
from omegaconf.errors import (
    ConfigAttributeError,
    ConfigKeyError,
    OmegaConfBaseException,
    ValidationError,
)

from agrl.distill import TEACHER_CHOICES
from agrl.envs import ACTION_MODES
from agrl.learn import START_CHOICES
from agrl.learn.factories import noiseless_robots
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


def _choice(values: Iterable[str], help: str = "", default: Any = MISSING) -> Any:
    """A string that must be one of ``values`` (in its metadata), with its description."""
    return field(default=default, metadata={"choices": tuple(values), "help": help})


def _bounded(default: Any = MISSING, help: str = "", **bounds: float) -> Any:
    """A field with its description and bounds (``ge``, ``gt``, ``le``, ``lt``, ``items_ge``)
    in its metadata; a group's own keys have no default (its YAML file holds them), a lever's
    keys have theirs here."""
    return field(default=default, metadata={"help": help, **bounds})


def _flag(help: str) -> Any:
    """A true-or-false setting with its description."""
    return field(default=MISSING, metadata={"help": help})


def _group(schema: type, help: str = "") -> Any:
    """A group's node: untyped in its parent, for its file lists its schema (Hydra checks it
    there), and checked as ``schema`` by :func:`config_errors`."""
    return field(default=MISSING, metadata={"schema": schema, "help": help})


def _lever(schema: type, help: str) -> Any:
    """A lever's node: null when off, ``schema``'s settings when on. Untyped for Hydra, whose
    overrides cannot turn on a typed node that is null (``learn.her={}``); checked as
    ``schema`` by :func:`config_errors` after :func:`with_lever_defaults` filled in the keys
    the user left out."""
    return field(default=None, metadata={"lever": schema, "help": help})


def _union(key: str, members: dict[str, type], help: str = "") -> Any:
    """A node whose schema is the member that its ``key`` names: untyped in its parent (a
    group's file lists its own) and checked as that member by :func:`config_errors`."""
    return field(default=MISSING, metadata={"union": (key, members), "help": help})


@dataclass
class CellConfig:
    """Go-Explore's cell rule: when a state opens a new cell of the archive (goal-feature
    units)."""

    kind: str = _choice(
        CELL_KINDS,
        "distance: a state opens a cell far enough from every archived one; grid: one cell per "
        "box of a grid",
    )
    threshold: float | None = _bounded(
        help="distance rule: a state opens a cell >= this far from every archived one", gt=0
    )
    cell_size: float | None = _bounded(help="grid rule: the box size", gt=0)


# Untyped for Hydra: each file holds its kind's keys only (threshold or cell_size).
CELL = {kind: CellConfig for kind in CELL_KINDS}


@dataclass
class WaypointsConfig:
    """Waypoints planned through the exploration archive (agrl.modules.ArchivePlanner), in
    goal-feature units: the waypoint agent's evaluation and the planner's other users †."""

    enabled: bool = _flag(
        "also evaluate the policy aimed at waypoints planned through the archive (the "
        "eval_waypoints/... metrics) †"
    )
    link_radius: float = _bounded(help="archive cells closer than this are linked †", gt=0)
    spacing: float = _bounded(help="path length between consecutive waypoints †", gt=0)
    reach_radius: float = _bounded(help="a waypoint is passed within this distance †", gt=0)
    clearance_radius: float = _bounded(
        help="a cell's density counts its neighbours within this distance †", gt=0
    )
    clearance_weight: float = _bounded(
        help="links through sparse cells (the borders of explored space, against obstacles) "
        "cost 1 + weight (1 - density)^2 times more †",
        ge=0,
    )


@dataclass
class _EnvStageConfig:
    """The entries of an env config that say how the stages use the env."""

    cell: Any = _union("kind", CELL, help="Go-Explore's cell rule for this robot's goal features")
    uniform_states: int = _bounded(
        help="AGRL-'s sample count (the size of the original archive)", ge=1
    )
    success_threshold: float = _bounded(
        help="evaluation: a target is reached within this distance", gt=0
    )
    robot_frame_goal: bool = _flag(
        "learning: append the decoded goal in the robot frame to the observation (the arm: the "
        "joint-space error, decoded goal - joints); the paper's observation has none †"
    )
    robot_frame_scale: float = _bounded(help="... divided by this †", gt=0)
    train_start: str = _choice(
        START_CHOICES,
        "where training episodes start (learn.start): fixed: the start pose; archive †: "
        "archived states",
    )


# A member's fields follow its bases' in reverse order: an env's own arguments come first, as
# in its files.
@dataclass
class _DiffDriveArguments:
    """The differential-drive robot's name and keyword arguments of agrl.envs.DiffDriveEnv."""

    name: str = _choice(("diffdrive",), "which env class: the differential-drive robot")
    map: str = _flag(
        "a built-in map (dots, maze, alley_right) or an image file (black = obstacle; square, "
        "scaled to 600 x 600)"
    )
    start: list[float] = _flag("start pose (x, y, theta) of every episode and of exploration")
    max_steps: int = _bounded(help="episode length (truncation, never termination)", ge=1)
    substeps: int = _bounded(help="kinematic moves per step, each undone on collision", ge=1)
    robot_radius: float = _bounded(help="disk radius; centres never come nearer an obstacle", gt=0)
    wheel_separation: float = _bounded(help="distance between the wheels", gt=0)
    max_wheel_speed: float = _bounded(help="wheel travel per move at a command of 1", gt=0, le=5)
    action: str = _choice(
        ACTION_MODES,
        "dv (the paper's robot): (turn, speed) through the authors' controller, a step turns "
        "<= 0.79 rad; wheels †: the (left, right) wheel commands, a step turns <= 0.25 rad",
    )
    sticky_walls: bool = _flag(
        "a move undone on collision keeps the heading too (fastsim's default, the paper's "
        "simulator); false †: the robot still makes the turn, so it can turn away from an "
        "obstacle it pushes against"
    )
    lasers: int = _bounded(
        help="range readings over the robot's front appended to the observation († when > 0)",
        ge=0,
    )
    laser_fov: float = _bounded(
        help="their field of view, degrees, centred on the heading", gt=0, le=360
    )
    laser_range: float = _bounded(help="their range, units", gt=0)


@dataclass
class DiffDriveConfig(_EnvStageConfig, _DiffDriveArguments):
    """The differential-drive robot's env group: its arguments, then how the stages use it."""

    waypoints: WaypointsConfig | None = _flag(
        "the archive planner's settings (waypoints through explored space) †; null: none"
    )


@dataclass
class _ArmArguments:
    """The arm's name and keyword arguments of agrl.envs.BatchedArmEnv."""

    name: str = _choice(("arm",), "which env class: the 7-DOF arm in the capsule")
    max_steps: int = _bounded(help="episode length", ge=1)
    capsule_height: float = _bounded(
        help="height of the vertical segment the end effector must stay near, m", gt=0
    )
    capsule_radius: float = _bounded(help="its radius, m", gt=0)
    orientation_tolerance: float = _bounded(
        help="allowed end-effector rotation from the start, rad", gt=0
    )
    num_threads: int = _bounded(help="MuJoCo batch threads (0: every core)", ge=0)


@dataclass
class ArmConfig(_EnvStageConfig, _ArmArguments):
    """The arm's env group: its arguments, then how the stages use it."""


@dataclass
class GoExploreConfig:
    """Go-Explore (paper Algo. 1): robots returned to archive cells, then random steps from
    there; the archive keeps the states that open new cells."""

    kind: str = _choice(("go_explore",), "Go-Explore (paper Algo. 1)")
    env_steps: int = _bounded(help="env-step budget, all robots counted", ge=1)
    num_envs: int = _bounded(help="robots returned to archive cells per iteration", ge=1)
    explore_steps: int = _bounded(
        help="random steps after each return (at most the env's max_steps)", ge=1
    )
    repeat_action_prob: float = _bounded(
        help="probability of repeating the previous random action (Go-Explore's sticky random "
        "actions)",
        ge=0,
        lt=1,
    )
    selection: str = _choice(
        SELECTORS,
        "which cells to return to: uniform: every cell alike; count: 1/sqrt(1 + chosen); "
        "frontier: 1/sqrt((1 + chosen)(1 + visits)); start: the start only (a random walk)",
    )
    cell: Any = _union("kind", CELL, help="the archive's cell rule, the env's (env.cell)")


@dataclass
class UniformConfig:
    """AGRL- (the paper's baseline): states uniform over the env's state box, without
    interaction, so obstacles and constraints are ignored."""

    kind: str = _choice(("uniform",), "AGRL-: states uniform over the env's state box")
    num_states: int = _bounded(
        help="how many states (env.uniform_states: the original archive's size)", ge=1
    )
    num_envs: int = _bounded(help="envs built (the env is only asked for its state box)", ge=1)
    cell: Any = _union("kind", CELL, help="the archive's cell rule, the env's (env.cell)")


@dataclass
class TrainConfig:
    """The goal model's fitting on the archive, with Adam."""

    epochs: int = _bounded(help="passes over the archive", ge=0)
    batch_size: int = _bounded(help="samples per Adam step", ge=1)
    lr: float = _bounded(help="Adam learning rate (no weight decay)", gt=0)


@dataclass
class _NetworksConfig:
    """The encoder's and decoder's settings, common to the VAE and the VQ-VAE."""

    hidden_sizes: list[int] = _bounded(
        help="encoder hidden widths; the decoder uses them reversed", items_ge=1
    )
    activation: str = _choice(ACTIVATIONS, "hidden activation")
    decoder_log_var_clamp: list[float] | None = _flag(
        "soft clamp (low, high) of the decoder log-variance (normalised units); null: none"
    )
    normalize: bool = _flag(
        "standardise goal features with the archive's mean and std; false: raw units"
    )


@dataclass
class _VAECode:
    """The VAE's code: a continuous latent."""

    latent_dim: int = _bounded(
        help="size of the latent z, the code the policy is conditioned on", ge=1
    )


@dataclass
class VAEModelConfig(_NetworksConfig, _VAECode):
    """The VAE's networks (GaussianVAE; the goal features' size comes from the env)."""


@dataclass
class VAELossConfig:
    """The VAE's loss (paper eq. 5): reconstruction plus beta times the KL term."""

    beta: float = _bounded(
        help="weight of the KL divergence of q(z given s) from N(0, I) (summed over latent "
        "dims, batch mean)",
        ge=0,
    )
    reconstruction: str = _choice(
        ("gaussian_nll", "mse"),
        "gaussian_nll: the decoder's NLL, which learns the variance; mse: its mean only",
    )
    reduction: str = _choice(
        ("sum", "mean"),
        "reconstruction over the batch: sum (the original's; fixes beta's meaning) or mean",
    )


@dataclass
class VAEConfig:
    """The Gaussian VAE goal space (paper section IV-B, eq. 5): the policy sees its latent
    code."""

    kind: str = _choice(("vae",), "goal-model kind: the Gaussian VAE")
    model: VAEModelConfig = _flag("the encoder's and decoder's settings")
    loss: VAELossConfig = _flag("the VAE loss's settings")
    train: TrainConfig = _flag("the fitting's settings")


@dataclass
class _VQVAECodes:
    """The VQ-VAE's codebook of discrete codes."""

    num_codes: int = _bounded(help="codebook size K: the policy sees a K-dim one-hot", ge=1)
    embedding_dim: int = _bounded(help="size of each codebook vector", ge=1)


@dataclass
class VQVAEModelConfig(_NetworksConfig, _VQVAECodes):
    """The VQ-VAE's codebook and networks (the goal features' size comes from the env)."""


@dataclass
class VQVAELossConfig:
    """The VQ-VAE's loss: reconstruction, codebook and commitment terms."""

    commitment: float = _bounded(
        help="weight of the commitment term, the squared distance from the encoder's output to "
        "its code (gradient stopped)",
        ge=0,
    )
    reconstruction: str = _choice(
        ("gaussian_nll", "mse"),
        "gaussian_nll: the decoder's NLL, needed to learn the variance (the log reward); mse: "
        "its mean only (the original's ablation)",
    )
    reduction: str = _choice(
        ("sum", "mean"), "reconstruction over the batch: mean (the original's) or sum"
    )
    restart_dead_codes: bool = _flag(
        "move codes no sample chose in an epoch onto encoder outputs of data"
    )


@dataclass
class VQVAEConfig:
    """The VQ-VAE goal space, the paper's discrete ablation: the policy sees a one-hot
    code."""

    kind: str = _choice(("vqvae",), "goal-model kind: the VQ-VAE")
    model: VQVAEModelConfig = _flag("the codebook's, encoder's and decoder's settings")
    loss: VQVAELossConfig = _flag("the VQ-VAE loss's settings")
    train: TrainConfig = _flag("the fitting's settings")


@dataclass
class JointModelConfig:
    """The identity goal model's settings (the goal features' size comes from the env)."""

    low: list[float] | None = _flag(
        "lower corner of the uniform goal prior (goal units); null: the archive's minimum"
    )
    high: list[float] | None = _flag(
        "upper corner of the uniform goal prior (goal units); null: the archive's maximum"
    )
    log_var: float = _flag("constant decoder log-variance (normalised units), for the log reward")
    normalize: bool = _flag(
        "standardise goal features with the archive's mean and std; false: raw units"
    )


@dataclass
class JointTrainConfig:
    """The identity model's fitting: nothing to learn."""

    epochs: int = _bounded(
        help="passes over the archive (0: nothing to train; fitting only sets the normaliser "
        "and the box)",
        ge=0,
    )


@dataclass
class JointConfig:
    """Raw goals, the joint-space baseline: the identity goal model, so the policy sees the
    goal features themselves."""

    kind: str = _choice(("joint",), "goal-model kind: raw goals (the identity model)")
    model: JointModelConfig = _flag("the identity model's settings")
    train: JointTrainConfig = _flag("the fitting's settings")


@dataclass
class HERConfig:
    """Hindsight relabelling of sampled goals (TorchRL's ``HERReplayBuffer``) †."""

    ratio: float = _bounded(
        0.8, "share of each sampled batch whose goal is relabelled †", ge=0, le=1
    )
    strategy: str = _choice(HER_STRATEGIES, "where relabelled goals come from †", default="future")


@dataclass
class GuideConfig:
    """Training episodes whose behaviour follows waypoints planned through the archive to their
    goal (the planner of ``env.waypoints``; stored with their own goal) †."""

    fraction: float = _bounded(MISSING, "share of training episodes so guided", gt=0, le=1)


@dataclass
class Sigma2DecayConfig:
    """Annealing of the exp reward's ``reward_sigma2`` (orig.); sampled rewards are recomputed
    at the current temperature."""

    factor: float = _bounded(MISSING, "``reward_sigma2`` is multiplied by this ...", gt=0, lt=1)
    episodes: int = _bounded(4000, "... every this many training episodes", ge=1)


@dataclass
class GeodesicConfig:
    """Sampled rewards from d, the path cost through the archive graph of ``env.waypoints``
    (its ``link_radius`` and clearance costs) †."""

    mode: str = _choice(
        GEODESIC_MODES[1:],
        "shaping: r + gamma Phi(s') - Phi(s), Phi = -d(s, g) / scale (potential-based: the "
        "optimal policy is kept); reward: the reward replaced by -d(s', g) / scale",
    )
    scale: float = _bounded(100.0, "goal-feature units of d per unit of potential or reward", gt=0)
    heuristic_lambda: float | None = _bounded(
        None,
        "HuRL's horizon (Cheng, Kolobov and Swaminathan, NeurIPS 2021): the TD target discounts "
        "by heuristic_lambda x gamma while the shaping keeps gamma, so the potential stands in "
        "for the value beyond the short horizon (0: the critic learns one step's shaped "
        "reward); needs mode=shaping and learn.n_step=1; null: off",
        ge=0,
        lt=1,
    )


@dataclass
class NoiselessGreedyConfig:
    """The greedy term also on states the robots without noise (``learn.noiseless``) visited
    lately, in training and in the final actor steps: a robot that stops by an obstacle fills
    the rest of its episode with the state where it stopped, which replayed batches seldom
    hold."""

    weight: float = _bounded(MISSING, "this term's weight", gt=0)
    states: int = _bounded(
        12800,
        "how many of their latest transitions are kept (first in, first out; at least one "
        "batch of theirs: learn.noiseless.fraction x learn.num_envs x env.max_steps)",
        ge=1,
    )


@dataclass
class GreedyConfig:
    """A second actor loss: the squared distance from the actor's action to the first critic's
    best of ``candidates`` uniform actions and the actor's own (policy improvement by
    sampling, Simmons-Edler et al., 2019): the policy gradient alone stays where the critic is
    flat round the actor's action, as for a robot pushing against an obstacle †."""

    weight: float = _bounded(MISSING, "the term's weight on replayed states (0: there none)", ge=0)
    candidates: int = _bounded(32, "uniform actions per state", ge=1)
    states: int = _bounded(256, "states per batch", ge=1)
    noiseless: Any = _lever(
        NoiselessGreedyConfig, "the same term on the noise-free robots' latest states; null: off"
    )


@dataclass
class NoiselessConfig:
    """Training robots whose every episode starts from the start pose and acts with the actor
    alone, without exploration noise, as evaluation does: where the deterministic actor gets
    stuck, noise shakes the other robots free, so those states are rare in the replay
    buffer †."""

    fraction: float = _bounded(MISSING, "share of the training robots so run", gt=0, le=1)


@dataclass
class FinalActorStepsConfig:
    """More actor steps after the budget on the final critics, which stay fixed, the actor
    validated for the selection too: an actor's success moves far within a few hundred actor
    steps even on a fixed critic, while validation and held-out success move together †."""

    steps: int = _bounded(MISSING, "actor steps", ge=1)
    validate_every: int = _bounded(250, "actor steps between validations", ge=1)


@dataclass
class SelectionConfig:
    """Model selection: the actor that did best on validation targets of its own (or the last)
    is the one evaluated on the held-out targets, reported (``eval.json``'s ``selected`` says
    when it was trained) and saved †."""

    every: int = _bounded(MISSING, "env steps between validations (and one at the end)", ge=1)
    seed: int = _bounded(
        20240202, "seed of the validation targets (eval_targets of them); not eval_seed", ge=0
    )
    final_actor_steps: Any = _lever(
        FinalActorStepsConfig, "more actor steps on the final critics; null: none"
    )


@dataclass
class LearnConfig:
    """Goal-conditioned TD3 (the paper's section IV-C) on TorchRL's ``TD3Loss``, ``Collector``
    and replay buffer, and its evaluation. Each lever that is not the paper's is a node: null
    when off, its own settings when on (``learn.her={}`` for its defaults,
    ``learn.selection={every:25600}``, ``learn.her=null`` off again)."""

    env_steps: int = _bounded(help="training budget, all robots counted", ge=1)
    num_envs: int = _bounded(help="robots stepped in parallel by the collector", ge=1)
    goals: str = _choice(
        GOAL_SAMPLERS,
        "training goals: prior: z ~ N(0, I), decoded (the paper's text); posterior: z ~ "
        "q(z given x) of a uniform archive state (orig.); learned_prior: a Gaussian mixture "
        "fitted to the archive's encodings († VAE only); evaluation always gives the target's "
        "code",
    )
    start: str = _choice(
        START_CHOICES,
        "training starts: fixed: the env's start pose; archive †: archived states (Go-Explore's "
        "free set_state); evaluation always starts at the pose",
    )
    fixed_start_fraction: float = _bounded(
        help="with start=archive, about this share of the episodes still starts from the start "
        "pose, where evaluation starts († when > 0)",
        ge=0,
        lt=1,
    )
    warmup_frames: int = _bounded(help="uniform random actions before the policy acts", ge=0)
    updates_per_step: float = _bounded(help="gradient steps per env step", ge=0)
    batch_size: int = _bounded(help="transitions per gradient step", ge=1)
    buffer_size: int = _bounded(help="replay capacity, transitions (>= env_steps with her)", ge=1)
    n_step: int = _bounded(
        help="steps per TD target († when > 1): the discounted rewards of k <= n steps, then "
        "gamma^k Q(s_{t+k}); a window stops at its episode's end; rewards recomputed from the "
        "steps' achieved goals after relabelling or annealing; 1: TD3's own",
        ge=1,
    )
    gamma: float = _bounded(help="discount (time-limit ends bootstrap: truncated)", ge=0, le=1)
    tau: float = _bounded(help="target-network soft-update rate", gt=0, le=1)
    policy_noise: float = _bounded(help="TD3 target-policy smoothing noise (std)", ge=0)
    noise_clip: float = _bounded(help="... and its clip", ge=0)
    policy_delay: int = _bounded(help="critic steps per actor step", ge=1)
    loss_function: str = _choice(
        LOSS_FUNCTIONS, "critic regression loss: l2 (the original TD3's), smooth_l1 †, l1 †"
    )
    actor_lr: float = _bounded(help="the actor's Adam learning rate", gt=0)
    actor_lr_end: float | None = _bounded(
        help="the actor's rate annealed linearly to this (at most actor_lr) over the run's actor "
        "steps († when set; torch's LinearLR): a smaller step late keeps the actor from "
        "drifting as far between two evaluations; null: constant",
        gt=0,
    )
    critic_lr: float = _bounded(help="the critics' Adam learning rate", gt=0)
    exploration_sigma: float = _bounded(
        help="Gaussian exploration noise std at the start ...", ge=0
    )
    exploration_sigma_end: float = _bounded(
        help="... annealed linearly to this over the budget", ge=0
    )
    actor_hidden: list[int] = _bounded(help="the actor's widths", items_ge=1)
    critic_hidden: list[int] = _bounded(
        help="the twin critics' widths (of each MRN encoder)", items_ge=1
    )
    critic: str = _choice(
        CRITICS,
        "the critics: mlp, or mrn †, the Metric Residual Network (Liu et al., AAAI 2023): Q = b "
        "- (a metric + an asymmetric residual) between embeddings of (s, a) and of g",
    )
    critic_embedding: int = _bounded(help="the MRN's embedding size", ge=1)
    critic_layer_norm: bool = _flag(
        "LayerNorm after each hidden layer of the MLP critics († when true)"
    )
    critic_geodesic: bool = _flag(
        "the MLP critics also see d(s, g) through the archive graph of env.waypoints, over its "
        "diameter, and the direction of its first leg in the robot's frame, for s and s' († "
        "when true; an asymmetric actor-critic, Pinto et al., RSS 2018): in training only, the "
        "actor acts on its observation and the goal's code alone"
    )
    actor_average: float | None = _bounded(
        help="decay of a moving average of the actor's weights, updated after every actor step "
        "(† when set; weight averaging, Nikishin et al., 2018): the average is the actor "
        "evaluated, selected and saved, the actor itself explores and is trained; null: the "
        "actor itself",
        gt=0,
        lt=1,
    )
    her: Any = _lever(HERConfig, "hindsight relabelling †; null: off")
    guide: Any = _lever(GuideConfig, "planner-guided episodes †; null: off")
    sigma2_decay: Any = _lever(
        Sigma2DecayConfig, "the exp reward's temperature annealed (orig.); null: constant"
    )
    geodesic: Any = _lever(
        GeodesicConfig, "rewards from the distance through explored space †; null: off"
    )
    noiseless: Any = _lever(NoiselessConfig, "robots that train as evaluation runs †; null: none")
    greedy: Any = _lever(
        GreedyConfig, "the actor also regressed onto its critic's best sampled action †; null: off"
    )
    selection: Any = _lever(
        SelectionConfig, "the best validated actor reported †; null: the last actor"
    )
    eval_every: int = _bounded(help="env steps between evaluations on the held-out targets", ge=1)
    eval_targets: int = _bounded(
        help="held-out targets from env.sample_valid_goals (never the archive)", ge=1
    )
    eval_seed: int = _bounded(
        help="their fixed seed: every run is evaluated on the same targets", ge=0
    )
    success_threshold: float = _bounded(help="final distance counted as success", gt=0)
    checkpoint_every: int = _bounded(
        help="env steps between atomic checkpoints (resume=true continues)", ge=1
    )


@dataclass
class DistillConfig:
    """DAgger distillation of the waypoint agent (the learned actor aimed at waypoints planned
    through the archive) into a student given only the target's code †."""

    iterations: int = _bounded(help="DAgger rounds: collect, label, train, evaluate", ge=1)
    num_envs: int = _bounded(
        help="robots per round, one episode each toward goals from the prior", ge=1
    )
    beta_decay: float = _bounded(
        help="round k acts as the teacher with probability beta_decay ** k", ge=0, le=1
    )
    steps_per_iteration: int = _bounded(help="Adam steps per round on all labels so far", ge=0)
    batch_size: int = _bounded(help="labels per Adam step", ge=1)
    lr: float = _bounded(help="Adam learning rate", gt=0)
    hidden: list[int] = _bounded(help="the student's MLP widths", items_ge=1)
    target_clip: float = _bounded(help="teacher pre-tanh actions clipped to +-this", gt=0)
    teacher: str = _choice(
        TEACHER_CHOICES,
        "the teacher's waypoint: replan: one spacing ahead on the path from the current state, "
        "re-planned every step; track: the current one of a path planned at the episode's start",
    )
    replan_distance: float = _bounded(
        help="track: a robot this far from its waypoint gets a new plan", gt=0
    )
    start: str = _choice(
        START_CHOICES,
        "rollouts from the env's start pose (fixed, where evaluation starts) or from archived "
        "states (archive)",
    )


@dataclass
class LoggerConfig:
    """Where metrics stream (metrics.csv and the figures are written whatever the logger)."""

    backend: str = _choice(
        BACKENDS,
        "csv: TorchRL's CSVLogger, one file per metric under run_dir/logs/scalars/; wandb: "
        "TorchRL's WandbLogger; none: no stream",
    )


@dataclass
class WandbLoggerConfig(LoggerConfig):
    """TorchRL's WandbLogger: config, metrics and figures, runs grouped as <recipe>/<label>
    so that a configuration's seeds form one band."""

    project: str | None = _flag("the wandb project")
    offline: bool | None = _flag(
        "null: offline (files in run_dir/wandb/) unless a key is configured (WANDB_API_KEY or "
        "wandb login); true, false: forced"
    )


@dataclass
class Config:
    """The composed config (``agrl/conf/config.yaml`` with its groups)."""

    reward: str = _choice(
        REWARDS, "the goal-conditioned reward (group reward/), computed at every step"
    )
    env: Any = _union(
        "name",
        {"diffdrive": DiffDriveConfig, "arm": ArmConfig},
        help="the robot and map, and how the stages use it (group env/)",
    )
    explore: Any = _union(
        "kind",
        {"go_explore": GoExploreConfig, "uniform": UniformConfig},
        help="how the archive is built (group explore/)",
    )
    goal_space: Any = _union(
        "kind",
        {"vae": VAEConfig, "vqvae": VQVAEConfig, "joint": JointConfig},
        help="the goal model (group goal_space/)",
    )
    learn: Any = _group(LearnConfig, help="the learning stage, goal-conditioned TD3 (group learn/)")
    distill: Any = _group(DistillConfig, help="the distillation stage (group distill/) †")
    logger: Any = _union(
        "backend",
        {"csv": LoggerConfig, "wandb": WandbLoggerConfig, "none": LoggerConfig},
        help="where metrics stream (group logger/)",
    )
    reward_sigma2: float = _bounded(
        help="temperature of the exp reward, goal-feature units (orig.)", gt=0
    )
    recipe: str = _flag("the experiment a run belongs to (recipes set it; the wandb group)")
    label: str = _flag("the configuration's name in reports and wandb")
    seed: int = _bounded(help="root of every random stream of every stage", ge=0)
    run_stages: list[str] = _flag(
        "the stages agrl run runs, in order (a stage may not come before one it reads)"
    )
    device: str = _flag(
        "cpu, cuda or cuda:N (one this machine lacks is refused before any stage runs)"
    )
    threads: int | None = _bounded(
        help="torch CPU threads (null: torch's default, every core)", ge=1
    )
    run_dir: str = _flag(
        "the run directory (runs/<date>_<time>; with resume=true, the run under runs/ active last)"
    )
    resume: bool = _flag(
        "continue a killed run: finished stages are skipped, learning resumes from its "
        "checkpoint; other config or code is refused"
    )
    cache: bool = _flag(
        "reuse a stage whose key is unchanged, from run_dir or cache_dir; false: recompute"
    )
    cache_dir: str = _flag("the stage cache, by stage and key ($AGRL_CACHE_DIR or runs/cache)")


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


def is_dataclass_type(kind: Any) -> bool:
    """Whether ``kind`` is a dataclass (a nested group of settings), not one of its values."""
    return isinstance(kind, type) and dataclasses.is_dataclass(kind)


def describe(kind: Any, bounds: dict[str, Any]) -> str:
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


def without_none(kind: Any) -> Any:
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
        bounds.pop("help", None)
        kind = bounds.pop("schema", kind)
        if "lever" in bounds:
            _check_lever(bounds["lever"], value, path, errors)
            continue
        if "union" in bounds:
            discriminator, members = bounds.pop("union")
            choice = value.get(discriminator) if isinstance(value, dict) else None
            if choice not in members:
                allowed = ", ".join(members)
                errors.append(f"{path}.{discriminator}={choice!r}: expected one of {allowed}")
                continue
            kind = members[choice]
        optional = without_none(kind)
        if optional is not None:
            if value is None:
                continue
            kind = optional
        if is_dataclass_type(kind):
            if isinstance(value, dict):
                _check(kind, value, f"{path}.", errors)
            else:
                errors.append(f"{path}={value!r}: expected a group of settings")
        elif not _fits(kind, value, bounds):
            errors.append(f"{path}={value!r}: expected {describe(kind, bounds)}")


def _check_lever(schema: type, value: Any, path: str, errors: list[str]) -> None:
    """A lever's node: null (off), or ``schema``'s settings with every required key set."""
    if value is None:
        return
    if not isinstance(value, dict):
        errors.append(
            f"{path}={value!r}: expected null (off) or its settings, e.g. {path}={{}} for its "
            "defaults (docs/configuration.md)"
        )
        return
    for required in dataclasses.fields(schema):
        if required.default is MISSING and required.name not in value:
            kind = typing.get_type_hints(schema)[required.name]
            expected = describe(kind, dict(required.metadata))
            errors.append(f"{path}.{required.name}: missing: expected {expected}")
    _check(schema, value, f"{path}.", errors)


def _unknown_key(path: str) -> str:
    group, _, key = path.rpartition(".")
    return f"{path}: unknown key: {group or 'the config'} has no setting {key!r} (agrl run --help)"


def config_errors(cfg: DictConfig) -> list[str]:
    """Every ``key=value`` of the composed ``cfg`` that the schema refuses (resolved first),
    each as one line naming the key, the value and what is allowed; then, when every value
    fits, every rule between keys that ``cfg`` breaks (:func:`rule_errors`)."""
    errors: list[str] = []
    values = OmegaConf.to_container(cfg, resolve=True)
    _check(Config, values, "", errors)
    return errors or rule_errors(values)


def rule_errors(values: dict[str, Any]) -> list[str]:
    """The rules between keys that a composed config (resolved, as plain containers) breaks,
    one line each: what the setting needs and what the config has."""
    learn, env = values["learn"], values["env"]
    errors = []
    graph_users = [
        name
        for name, on in (
            ("learn.geodesic", learn["geodesic"] is not None),
            ("learn.critic_geodesic", learn["critic_geodesic"]),
            ("learn.guide", learn["guide"] is not None),
        )
        if on
    ]
    if graph_users and env.get("waypoints") is None:
        errors.append(
            f"{graph_users[0]} uses the archive graph of the env's waypoint settings, but "
            f"env={env['name']} has no env.waypoints"
        )
    geodesic = learn["geodesic"]
    horizon = None if geodesic is None else geodesic["heuristic_lambda"]
    if horizon is not None and (geodesic["mode"] != "shaping" or learn["n_step"] != 1):
        errors.append(
            f"learn.geodesic.heuristic_lambda={horizon} shortens the horizon behind the "
            "geodesic potential: it needs learn.geodesic.mode=shaping and learn.n_step=1, got "
            f"{geodesic['mode']} and {learn['n_step']}"
        )
    if learn["actor_lr_end"] is not None and learn["actor_lr_end"] > learn["actor_lr"]:
        errors.append(
            f"learn.actor_lr_end={learn['actor_lr_end']} anneals the actor's rate down: it "
            f"must be at most learn.actor_lr={learn['actor_lr']}"
        )
    if learn["her"] is not None and learn["buffer_size"] < learn["env_steps"]:
        # TorchRL's HERReplayBuffer fails on its first sample after the storage wraps around.
        errors.append(
            f"learn.her needs learn.buffer_size >= learn.env_steps ({learn['buffer_size']} < "
            f"{learn['env_steps']}): HERReplayBuffer cannot wrap around"
        )
    selection = learn["selection"]
    if selection is not None and selection["seed"] == learn["eval_seed"]:
        errors.append(
            f"learn.selection.seed={selection['seed']} equals learn.eval_seed: the validation "
            "targets would be the held-out ones"
        )
    noiseless = learn["noiseless"]
    robots = noiseless_robots(OmegaConf.create(values))
    if noiseless is not None and not robots:
        errors.append(
            f"learn.noiseless.fraction={noiseless['fraction']} of learn.num_envs="
            f"{learn['num_envs']} robots rounds to none"
        )
    visited = (learn["greedy"] or {}).get("noiseless")
    if visited is not None and robots:
        per_batch = robots * env["max_steps"]
        if visited["states"] < per_batch:
            errors.append(
                f"learn.greedy.noiseless.states={visited['states']} is less than the "
                f"{per_batch} transitions the robots without noise make per batch"
            )
    elif visited is not None and noiseless is None:
        errors.append(
            "learn.greedy.noiseless acts on the states of the robots without noise: it needs "
            "learn.noiseless"
        )
    return errors


def with_lever_defaults(cfg: DictConfig) -> DictConfig:
    """``cfg`` with each lever that is on completed by its schema's defaults for the keys it
    leaves out (``learn.her={}`` gets ``ratio`` and ``strategy``), in place; every composed
    config goes through it before it is checked or used.

    Example:
        >>> from hydra import compose, initialize_config_module
        >>> with initialize_config_module("agrl.conf", version_base=None):
        ...     cfg = compose("config", overrides=["learn.her={ratio:1.0}"])
        >>> dict(with_lever_defaults(cfg).learn.her)
        {'ratio': 1.0, 'strategy': 'future'}
    """
    _fill_levers(Config, cfg)
    return cfg


def _fill_levers(schema: type, node: DictConfig) -> None:
    for schema_field in dataclasses.fields(schema):
        inner = schema_field.metadata.get("lever") or schema_field.metadata.get("schema")
        if inner is None or not isinstance(node.get(schema_field.name), DictConfig):
            continue
        child = node[schema_field.name]
        if "lever" in schema_field.metadata:
            with open_dict(child):
                for key in dataclasses.fields(inner):
                    if key.name not in child and key.default is not MISSING:
                        child[key.name] = key.default
        _fill_levers(inner, child)


def _refusal(cause: OmegaConfBaseException) -> str:
    """OmegaConf's refusal of one key, in the words of :func:`config_errors`."""
    schema = cause.object_type
    if isinstance(cause, ConfigKeyError | ConfigAttributeError):
        return _unknown_key(cause.full_key)
    if isinstance(cause, ValidationError) and is_dataclass_type(schema):
        fields = {f.name: f for f in dataclasses.fields(schema)}
        if cause.key in fields:
            kind = typing.get_type_hints(schema)[cause.key]
            expected = describe(without_none(kind) or kind, dict(fields[cause.key].metadata))
            return f"{cause.full_key}={cause.value!r}: expected {expected}"
    return f"{cause.full_key}: {cause.msg.splitlines()[0]}"  # a list's item, say


def lever_paths(schema: type = Config, prefix: str = "") -> dict[str, type]:
    """Every lever's dotted path (``learn.her``, ``learn.selection.final_actor_steps``, ...)
    and its schema."""
    paths = {}
    for schema_field in dataclasses.fields(schema):
        inner = schema_field.metadata.get("lever") or schema_field.metadata.get("schema")
        if inner is not None:
            path = f"{prefix}{schema_field.name}"
            if "lever" in schema_field.metadata:
                paths[path] = inner
            paths.update(lever_paths(inner, f"{path}."))
    return paths


def lever_overrides(overrides: list[str]) -> list[str]:
    """``overrides`` with each one that sets a lever or a key of one as Hydra's add-or-override
    (``learn.her.ratio=0.5`` as ``++learn.her.ratio=0.5``): a lever that is off turns on with
    that key and its schema's defaults, one that is on takes a key its file left out (Hydra
    refuses both to a plain ``key=value``, the composed config being closed to new keys).

    Example:
        >>> lever_overrides(["learn.her.ratio=0.5", "learn.gamma=0.9", "+learn.guide={}"])
        ['++learn.her.ratio=0.5', 'learn.gamma=0.9', '+learn.guide={}']
    """
    paths = tuple(lever_paths())
    rewritten = []
    for override in overrides:
        key = override.partition("=")[0]
        under = any(key == path or key.startswith(path + ".") for path in paths)
        plain = override[:1] not in "+~" and "=" in override
        rewritten.append(f"++{override}" if plain and under else override)
    return rewritten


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
