"""A trained policy of a run directory, to act on one's own targets, and ``agrl evaluate``.

:func:`load_policy` rebuilds the policy of an ``agrl run`` (the distilled student, or the TD3
actor) with its goal encoder and the run's env config. It acts exactly as in the run's
evaluation: the target is given as its code (:meth:`~agrl.modules.GoalModel.encode`), and the
policy's inputs derived from the goal (the standardised ``"policy_goal"``, the robot-frame
goal) come from the env's own goal transforms.

``agrl evaluate run_dir=DIR [targets=FILE.csv] [policy=auto|actor|student]`` evaluates it
as :class:`~agrl.evaluate.Evaluator` does, on the targets of a CSV file (one per row, one
column per goal feature, e.g. ``x,y`` on the mobile robot's map; a header row is allowed)
or on the run's held-out targets, from the env's start pose, and writes
``DIR/evaluation/<csv stem, or held_out>-<actor or student>/``: ``eval.json`` (the metrics of
:class:`~agrl.evaluate.EvalResult`, with each target's final distance),
``trajectories.png`` and an animated ``episodes.gif``. The run's own files are untouched.

Example:
    >>> import torch
    >>> from tensordict import TensorDict
    >>> from agrl import load_policy
    >>> policy = load_policy(run_dir)  # the folder of an `agrl run`
    >>> targets = torch.tensor([[450.0, 120.0], [300.0, 300.0]])  # (x, y) on the map
    >>> env = policy.make_env(len(targets))
    >>> td = env.base_env.reset()  # the robot's own observation and pose
    >>> policy.act(td["observation"], targets, pose=td[policy.pose_key]).shape
    torch.Size([2, 2])
    >>> td = env.reset(TensorDict(goal=policy.encode(targets), batch_size=[2]))
    >>> rollout = env.rollout(10, policy, tensordict=td, auto_reset=False)
    >>> rollout["next", "achieved_goal"].shape
    torch.Size([2, 10, 2])
"""

from __future__ import annotations

import csv
import dataclasses
import json
import logging
import math
import sys
from pathlib import Path

import torch
from omegaconf import DictConfig, OmegaConf
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictModuleBase
from torchrl.envs import Compose, TransformedEnv

from agrl.artifacts import write_json
from agrl.discover import GOAL_MODEL_FILE
from agrl.distill import STUDENT_FILE, make_student
from agrl.envs.plotting import save_trajectories_gif, save_trajectories_png
from agrl.evaluate import EvalResult, Evaluator, evaluation_seeds
from agrl.factories import POLICY_GOAL, available_device, make_goal_env
from agrl.learn import ACTOR_FILE, make_actor_critic
from agrl.modules import (
    GoalModel,
    GoalTransform,
    RobotFrameGoal,
    load_goal_model,
)

log = logging.getLogger(__name__)

CONFIG_FILE = "config.yaml"
POLICY_CHOICES = ("auto", "actor", "student")
WRITTEN_BY = {GOAL_MODEL_FILE: "discover", ACTOR_FILE: "learn", STUDENT_FILE: "distill"}
EVALUATION_DIR = "evaluation"
HELD_OUT = "held_out"  # the output folder of the run's own held-out targets
EVAL_JSON = "eval.json"
TRAJECTORY_FIGURE = "trajectories.png"
EPISODES_GIF = "episodes.gif"
FIGURE_EPISODES = 16  # as in the run's own trajectory figures
GIF_EPISODES = 24
BAD_INPUT = 2  # exit status of unusable input, as the other commands use
USAGE = "usage: agrl evaluate run_dir=DIR [targets=FILE.csv] [policy=auto|actor|student]"
HELP = """Evaluates the run's policy (auto: the distilled student when there is one, else the TD3
actor) on the targets of a CSV file (one per row, one column per goal feature; a header row
is allowed), or on the run's held-out targets, and writes DIR/evaluation/<csv stem or
held_out>-<actor|student>/: eval.json, trajectories.png and episodes.gif."""


class Policy(TensorDictModuleBase):
    """A run's trained policy: a TensorDict module over the goal env's keys
    (``"observation"``, ``"policy_goal"`` -> ``"action"``), with its goal encoder and the
    run's config.

    Called on a tensordict of the env of :meth:`make_env`, it writes ``"action"`` (a policy
    for ``env.rollout``); :meth:`act` takes plain tensors and a target in goal-feature units.

    Args:
        module: the actor of :func:`~agrl.modules.make_td3_actor_critic` or the student of
            :func:`~agrl.distill.make_student`.
        goal_model: the goal model the policy is conditioned through.
        cfg: the run's config.
        kind: ``"actor"`` or ``"student"``.
        goal_inputs: the env's transforms of the goal into the policy's inputs (all of the
            goal env's but the goal sampling).
    """

    def __init__(
        self,
        module: TensorDictModule,
        goal_model: GoalModel,
        cfg: DictConfig,
        kind: str,
        goal_inputs: Compose,
    ) -> None:
        super().__init__()
        self.module = module
        self.goal_model = goal_model
        self.goal_inputs = goal_inputs
        self.cfg = cfg
        self.kind = kind
        self.in_keys = list(module.in_keys)
        self.out_keys = list(module.out_keys)

    @property
    def pose_key(self) -> str | None:
        """The env entry of the robot's pose that the robot-frame goal is computed from
        (``"state"`` on the mobile robot, ``"achieved_goal"`` on the arm); ``None`` when the
        policy gets no robot-frame goal."""
        frames = [t for t in self.goal_inputs if isinstance(t, RobotFrameGoal)]
        return frames[0].pose_key if frames else None

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        return self.module(tensordict)

    @torch.no_grad()
    def encode(self, target: torch.Tensor) -> torch.Tensor:
        """The codes ``[n, code_dim]`` of targets ``[n, goal_dim]`` (goal-feature units): what
        the policy is given of them."""
        return self.goal_model.encode(target.to(self.goal_model.device))

    @torch.no_grad()
    def inputs(
        self, observation: torch.Tensor, target: torch.Tensor, pose: torch.Tensor | None = None
    ) -> TensorDictBase:
        """The policy's inputs for the robot's own observations ``[n, obs_dim]`` (the base
        env's ``"observation"``), targets ``[n, goal_dim]`` and, when :attr:`pose_key` is not
        ``None``, poses (the base env's entry of that name).

        Raises:
            ValueError: no ``pose`` for a policy that needs one.
        """
        entries = {"observation": observation}
        if self.pose_key is not None:
            if pose is None:
                raise ValueError(
                    f"this policy gets the goal in the robot frame: pass pose= (the env's "
                    f"{self.pose_key!r} entry)"
                )
            entries[self.pose_key] = pose
        code = self.encode(target).to(observation.device)
        # The goal env decodes "goal_state" from the code at reset, as here.
        goal_state, _ = self.goal_model.decode(code)
        entries.update(goal=code, goal_state=goal_state.to(observation))
        td = TensorDict(entries, batch_size=observation.shape[:-1], device=observation.device)
        # What the env applies to each step's observations (``forward`` serves replay buffers).
        return self.goal_inputs._call(td)

    @torch.no_grad()
    def act(
        self, observation: torch.Tensor, target: torch.Tensor, pose: torch.Tensor | None = None
    ) -> torch.Tensor:
        """The actions ``[n, action_dim]`` toward targets ``[n, goal_dim]`` (goal-feature
        units) from the robot's observations ``[n, obs_dim]`` (and poses, see
        :meth:`inputs`)."""
        return self(self.inputs(observation, target, pose))["action"]

    def make_env(self, num_envs: int) -> TransformedEnv:
        """The run's goal env with ``num_envs`` robots, seeded as the evaluation's: reset it
        with ``TensorDict(goal=policy.encode(targets))`` and roll the policy out."""
        return make_goal_env(self.cfg, self.goal_model, num_envs, *evaluation_seeds(self.cfg))


def _first_line(error: Exception) -> str:
    """An exception's message in one line (torch's and YAML's span several)."""
    lines = str(error).strip().splitlines()
    return lines[0] if lines else type(error).__name__


def _load_state(path: Path, module: torch.nn.Module, device: str) -> None:
    try:
        state = torch.load(path, map_location=device, weights_only=True)
        module.load_state_dict(state)
    except Exception as error:  # zip, pickle and key/shape errors of many kinds
        raise ValueError(
            f"{path} is not a policy of this run's config: {_first_line(error)}"
        ) from error


def load_policy(run_dir: str | Path, which: str = "auto", device: str | None = None) -> Policy:
    """The trained policy of an ``agrl run`` directory.

    Args:
        run_dir: the run directory (``config.yaml``, ``goal_model.pt``, ``actor.pt``, maybe
            ``student.pt``).
        which: ``"actor"`` (the TD3 actor of ``agrl learn``), ``"student"`` (the distilled
            student of ``agrl distill``) or ``"auto"``: the student when there is one (the
            policy ``agrl run`` reports last), else the actor.
        device: where to put it (default: the run's ``device``, or the CPU on a machine
            without it: a run trained on CUDA loads anywhere).

    Raises:
        ValueError: in one line naming the file: a missing run directory or file, or a file
            that does not load.
    """
    if which not in POLICY_CHOICES:
        raise ValueError(f"policy={which!r}: expected one of {', '.join(POLICY_CHOICES)}")
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise ValueError(f"run directory {run_dir} does not exist")
    cfg = _load_config(run_dir / CONFIG_FILE)
    if device is not None:
        cfg.device = device
    elif available_device(cfg.device) != cfg.device:
        log.info(
            "%s was trained on %s, which this machine lacks: loading it on the CPU",
            run_dir,
            cfg.device,
        )
        cfg.device = "cpu"
    if which == "auto":
        which = "student" if (run_dir / STUDENT_FILE).is_file() else "actor"
    policy_file = STUDENT_FILE if which == "student" else ACTOR_FILE
    for name in (GOAL_MODEL_FILE, policy_file):
        if not (run_dir / name).is_file():
            stage = WRITTEN_BY[name]
            raise ValueError(f"{run_dir / name} is missing: run `agrl {stage}` in {run_dir}")
    goal_model = load_goal_model(run_dir / GOAL_MODEL_FILE, device=cfg.device)
    env = make_goal_env(cfg, goal_model, 1, *evaluation_seeds(cfg))
    observation_dim = env.observation_spec["observation"].shape[-1]
    goal_dim = env.observation_spec[POLICY_GOAL].shape[-1]
    if which == "student":
        module = make_student(
            observation_dim, goal_dim, env.action_spec, hidden=tuple(cfg.distill.hidden)
        )
    else:
        module, _ = make_actor_critic(cfg, env)
    _load_state(run_dir / policy_file, module, cfg.device)
    module.requires_grad_(False)
    goal_inputs = Compose(*(t.clone() for t in env.transform if not isinstance(t, GoalTransform)))
    return Policy(module, goal_model, cfg, which, goal_inputs)


def _load_config(path: Path) -> DictConfig:
    if not path.is_file():
        raise ValueError(f"{path} is missing: not the run directory of an `agrl run`")
    try:
        cfg = OmegaConf.load(path)
    except Exception as error:  # YAML and decoding errors
        raise ValueError(f"{path} is not a readable config: {_first_line(error)}") from error
    if not isinstance(cfg, DictConfig) or "env" not in cfg or "learn" not in cfg:
        raise ValueError(f"{path} is not the config of an `agrl run` (no env or learn)")
    return cfg


def read_targets(path: str | Path, goal_dim: int) -> torch.Tensor:
    """The targets ``[n, goal_dim]`` of a CSV file: one per row, ``goal_dim`` numbers each; a
    first row without any number is a header; blank lines are skipped.

    Raises:
        ValueError: naming the file (and row): missing, unreadable, empty, or a row with
            another number of columns or a value that is not a finite number.
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"targets file {path} does not exist")
    rows = []
    try:
        with open(path, newline="") as file:
            reader = csv.reader(file)
            for cells in reader:
                if not cells or all(not c.strip() for c in cells):
                    continue
                values = [_number(c) for c in cells]
                if not rows and all(v is None for v in values):
                    continue  # the header
                where = f"{path} row {reader.line_num}"
                if len(cells) != goal_dim:
                    raise ValueError(
                        f"{where}: {len(cells)} columns, expected {goal_dim} (the goal features)"
                    )
                bad = next((c for c, v in zip(cells, values) if v is None), None)
                if bad is not None:
                    raise ValueError(f"{where}: {bad.strip()!r} is not a finite number")
                rows.append(values)
    except (UnicodeDecodeError, csv.Error) as error:
        raise ValueError(f"{path} is not a readable CSV file: {error}") from error
    if not rows:
        raise ValueError(f"{path} holds no targets")
    return torch.tensor(rows, dtype=torch.float32)


def _number(cell: str) -> float | None:
    try:
        value = float(cell)
    except ValueError:
        return None
    return value if math.isfinite(value) else None


def evaluate_policy(
    run_dir: str | Path, targets: str | Path | None = None, which: str = "auto"
) -> tuple[Path, EvalResult]:
    """Evaluates the policy of ``run_dir`` (see :func:`load_policy`) on the targets of the
    CSV file ``targets`` (see :func:`read_targets`; ``None``: the run's held-out targets)
    and writes ``run_dir/evaluation/<csv stem or held_out>-<policy kind>/`` (see the module
    docstring).

    Returns:
        The output folder and the metrics.

    Raises:
        ValueError: naming the file at fault (see :func:`load_policy`, :func:`read_targets`).
    """
    policy = load_policy(run_dir, which)
    given = None if targets is None else read_targets(targets, policy.goal_model.goal_dim)
    evaluator = Evaluator(policy.cfg, policy.goal_model, targets=given, waypoints=False)
    result, rollout = evaluator(policy, env_steps=_trained_steps(Path(run_dir), policy.kind))
    name = HELD_OUT if targets is None else Path(targets).stem
    out_dir = Path(run_dir) / EVALUATION_DIR / f"{name}-{policy.kind}"
    trajectories = rollout["next", "achieved_goal"]
    # As the evaluator measures them, to the last bit.
    final = (trajectories - evaluator.targets[:, None]).norm(dim=-1)[:, -1]
    summary = {
        **dataclasses.asdict(result),
        "policy": policy.kind,
        "targets_file": None if targets is None else str(targets),
        "targets": evaluator.targets.tolist(),
        "final_distances": final.tolist(),
        "target_reconstruction": dataclasses.asdict(evaluator.reconstruction),
    }
    write_json(out_dir / EVAL_JSON, summary)
    title = f"{policy.kind}, target's code only: success {result.success:.2f}"
    save_trajectories_png(
        out_dir / TRAJECTORY_FIGURE,
        evaluator.base_env,
        trajectories[:FIGURE_EPISODES],
        goals=evaluator.targets[:FIGURE_EPISODES],
        title=title,
    )
    save_trajectories_gif(
        out_dir / EPISODES_GIF,
        evaluator.base_env,
        trajectories[:GIF_EPISODES],
        goals=evaluator.targets[:GIF_EPISODES],
        title=title,
    )
    return out_dir, result


def _trained_steps(run_dir: Path, kind: str) -> int:
    """The policy's training steps as the run recorded them (learn's env steps, or the
    student's teacher-labelled states); 0 when the record is unreadable."""
    name, section = ("distill.json", "student") if kind == "student" else ("eval.json", None)
    try:
        record = json.loads((run_dir / name).read_text())
        return int((record[section] if section else record)["env_steps"])
    except (OSError, ValueError, KeyError, TypeError):
        return 0


def main_evaluate(argv: list[str]) -> int:
    """``agrl evaluate run_dir=DIR [targets=FILE.csv] [policy=auto|actor|student]``; returns
    the exit status."""
    if argv[:1] in (["-h"], ["--help"]):
        print(f"{USAGE}\n\n{HELP}")
        return 0
    options: dict[str, str] = {}
    for arg in argv:
        key, sep, value = arg.partition("=")
        if not sep or key not in ("run_dir", "targets", "policy") or not value:
            print(f"agrl evaluate: error: {arg!r}: {USAGE}", file=sys.stderr)
            return BAD_INPUT
        options[key] = value
    if "run_dir" not in options:
        print(f"agrl evaluate: error: run_dir=DIR is required: {USAGE}", file=sys.stderr)
        return BAD_INPUT
    try:
        out_dir, result = evaluate_policy(
            options["run_dir"], options.get("targets"), options.get("policy", "auto")
        )
    except ValueError as error:
        print(f"agrl evaluate: error: {error}", file=sys.stderr)
        return BAD_INPUT
    log.info("evaluation: %s", out_dir)
    log.info(
        "success=%.4g, final_distance_mean=%.4g, final_distance_median=%.4g, n_targets=%d",
        result.success,
        result.final_distance_mean,
        result.final_distance_median,
        result.n_targets,
    )
    return 0
