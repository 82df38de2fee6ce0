"""What the learning stage writes: ``metrics.csv`` and the trajectory figures at every
evaluation on the held-out targets, then ``eval.json``, ``actor.pt`` and the learning curve."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
from matplotlib.ticker import EngFormatter
from omegaconf import DictConfig
from torchrl.record.loggers import Logger

from agrl.artifacts import write_csv, write_json, write_torch
from agrl.envs.plotting import save_figure, save_trajectories_png
from agrl.evaluate import EvalResult, Evaluator, TargetReconstruction
from agrl.learn.checkpoint import Progress
from agrl.learn.factories import Agent
from agrl.learn.selection import ActorSelection
from agrl.loggers import log_figures, log_metrics
from agrl.modules import CellArchive, GoalModel

ACTOR_FILE = "actor.pt"
METRICS_CSV = "metrics.csv"
EVAL_JSON = "eval.json"
CURVE_FIGURE = "learning_curve.png"
TRAJECTORY_FIGURE = "trajectories.png"
WAYPOINT_FIGURE = "trajectories_waypoints.png"
WAYPOINT_PREFIX = "eval_waypoints/"
METRIC_NAMES = (
    "env_steps",
    "updates",
    "seconds",
    "eval/success",
    "eval/final_distance_mean",
    "eval/final_distance_median",
    "eval/sum_sq_error",
    "train/loss_qvalue",
    "train/loss_actor",
    "train/q_value",
    "train/reward",
    "train/goal_valid",
    "train/reward_sigma2",
    "charts/SPS",
)
WAYPOINT_METRIC_NAMES = tuple(
    f"{WAYPOINT_PREFIX}{k}"
    for k in ("success", "final_distance_mean", "final_distance_median", "sum_sq_error")
)


def plot_learning_curve(
    path: Path,
    rows: list[dict[str, float]],
    title: str,
    ceiling: TargetReconstruction,
    selection: ActorSelection | None = None,
    selected_success: float = 0.0,
) -> None:
    fig, (success_ax, distance_ax) = plt.subplots(1, 2, figsize=(11, 4.5))
    success_ax.axhline(
        ceiling.success,
        ls=":",
        color="grey",
        label="targets the goal space decodes within the threshold",
    )
    steps = [r["env_steps"] for r in rows]
    with_waypoints = WAYPOINT_METRIC_NAMES[0] in rows[0]
    evaluations = (("eval/", "direct", "C0"), (WAYPOINT_PREFIX, "with waypoints", "C1"))
    for prefix, name, colour in evaluations[: 2 if with_waypoints else 1]:
        label = f" ({name})" if with_waypoints else ""
        success = [r[f"{prefix}success"] for r in rows]
        success_ax.plot(steps, success, marker="o", color=colour, label=name)
        for stat, style in (("median", "-"), ("mean", "--")):
            values = [r[f"{prefix}final_distance_{stat}"] for r in rows]
            distance_ax.plot(
                steps, values, marker=".", ls=style, color=colour, label=f"{stat}{label}"
            )
    if selection is not None:
        validated = list(zip(*selection.state["history"]))
        success_ax.plot(*validated, ls="--", marker=".", color="C3", label="validation targets")
        selected = selection.state["env_steps"], selected_success
        success_ax.plot(*selected, marker="*", ms=14, ls="", color="C3", label="selected actor")
    success_ax.set_ylim(-0.02, 1.02)
    success_ax.set_ylabel("success on held-out targets")
    distance_ax.set_ylabel("final distance to the target")
    distance_ax.legend()
    success_ax.legend(fontsize="small")
    for ax in (success_ax, distance_ax):
        ax.set_xlabel("env steps")
        ax.xaxis.set_major_formatter(EngFormatter(sep=""))  # 400k, not 400000 run together
        ax.grid(alpha=0.3)
    fig.suptitle(title)
    save_figure(fig, path)


class LearnEvaluation:
    """The evaluations made during training (direct, and following waypoints when the env
    has ``env.waypoints``): each appends a row to ``metrics.csv`` and redraws the trajectory
    figures.

    Args:
        cfg: the run's config.
        goal_model: encodes the held-out targets.
        archive: plans the waypoints (when enabled).
        run_dir: where the metrics and figures go.
        logger: streams the ``eval/...`` metrics.
    """

    def __init__(
        self,
        cfg: DictConfig,
        goal_model: GoalModel,
        archive: CellArchive | None,
        run_dir: Path,
        logger: Logger | None,
    ) -> None:
        self.evaluator = Evaluator(cfg, goal_model, archive.goals if archive is not None else None)
        self.run_dir = run_dir
        self.logger = logger
        evaluator = self.evaluator
        self.columns = METRIC_NAMES
        self.evaluations = [("direct", evaluator, TRAJECTORY_FIGURE, "eval/", None)]
        if evaluator.waypoints is not None:
            self.columns += WAYPOINT_METRIC_NAMES
            follow = evaluator.follow_waypoints
            drawn = evaluator.waypoints[:16]
            self.evaluations.append(("waypoints", follow, WAYPOINT_FIGURE, WAYPOINT_PREFIX, drawn))

    def evaluate(self, actor: Any, frames: int, label: str = "") -> dict[str, EvalResult]:
        """Evaluates ``actor`` (trained for ``frames`` env steps) and draws its trajectories."""
        results = {}
        for name, run, figure, _, waypoints in self.evaluations:
            results[name], rollout = run(actor, frames)
            save_trajectories_png(
                self.run_dir / figure,
                self.evaluator.base_env,
                rollout["next", "achieved_goal"][:16],
                goals=self.evaluator.targets[:16],
                title=f"{name} evaluation{label} at {frames} env steps: "
                f"success {results[name].success:.2f}",
                waypoints=waypoints,
            )
        return results

    def __call__(
        self, actor: Any, progress: Progress, train: dict[str, float], sps: float
    ) -> dict[str, EvalResult]:
        """Evaluates ``actor``, records the results in ``progress`` and ``metrics.csv``."""
        frames = progress.frames
        results = self.evaluate(actor, frames)
        metrics = {}
        for name, *_, prefix, _ in self.evaluations:
            metrics.update(results[name].as_metrics(prefix))
        progress.results = {name: dataclasses.asdict(r) for name, r in results.items()}
        row = {"env_steps": frames, "updates": progress.updates, "seconds": progress.seconds}
        row.update({**metrics, **train, "charts/SPS": sps})
        progress.rows.append(row)
        log_metrics(self.logger, metrics, step=frames)
        rows = [[r.get(k, "") for k in self.columns] for r in progress.rows]
        write_csv(self.run_dir / METRICS_CSV, self.columns, rows)
        return results


def write_outputs(
    cfg: DictConfig,
    run_dir: Path,
    logger: Logger | None,
    agent: Agent,
    evaluation: LearnEvaluation,
    selection: ActorSelection | None,
    progress: Progress,
) -> EvalResult:
    """``eval.json`` (from the last evaluation, or of the selected actor), ``actor.pt`` and
    the learning curve."""
    # From the last evaluation, which a run killed after its last checkpoint made before.
    results = {name: EvalResult(**values) for name, values in progress.results.items()}
    if not results:
        raise ValueError("learn.env_steps is smaller than one batch: nothing was trained")
    if selection is not None:
        actor = agent.evaluated_actor
        actor.load_state_dict(selection.state["actor"])
        chosen = selection.summary()
        results = evaluation.evaluate(actor, chosen["env_steps"], " of the selected actor")
    reconstruction = evaluation.evaluator.reconstruction
    summary = dataclasses.asdict(results["direct"])
    if "waypoints" in results:
        summary["waypoints"] = dataclasses.asdict(results["waypoints"])
    if selection is not None:
        summary["selected"] = selection.summary()
    summary["target_reconstruction"] = dataclasses.asdict(reconstruction)
    write_json(run_dir / EVAL_JSON, summary)
    write_torch(run_dir / ACTOR_FILE, agent.evaluated_actor.state_dict())
    title = f"{cfg.goal_space.kind} goals, {cfg.reward} reward"
    plot_learning_curve(
        run_dir / CURVE_FIGURE,
        progress.rows,
        title,
        reconstruction,
        selection,
        results["direct"].success,
    )
    figures = [CURVE_FIGURE, TRAJECTORY_FIGURE]
    figures += [WAYPOINT_FIGURE] if "waypoints" in results else []
    log_figures(logger, [run_dir / f for f in figures])
    return results["direct"]
