"""Figures and animations over any agrl env's goal space (the map, or the arm's capsule),
written atomically.

Every agrl env draws its own background (``env.plot_background(ax)``) and projects goal
features to 2-D (``env.goal_plot_xy(goals)``), so these helpers serve both robots.

Example:
    >>> import tempfile
    >>> from agrl.envs import DiffDriveEnv
    >>> from agrl.envs.plotting import save_trajectories_png
    >>> env = DiffDriveEnv(num_envs=4)
    >>> rollout = env.rollout(50, break_when_any_done=False)
    >>> out = tempfile.mkdtemp() + "/trajectories.png"
    >>> save_trajectories_png(out, env, rollout["next", "achieved_goal"]).name
    'trajectories.png'
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import torch  # noqa: E402


def save_figure(fig: Any, path: str | Path, dpi: int = 120) -> Path:
    """Saves a matplotlib figure as PNG atomically (temp file + rename) and closes it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=".png")
    os.close(handle)
    try:
        fig.savefig(tmp, dpi=dpi, bbox_inches="tight")
        os.replace(tmp, path)
    finally:
        plt.close(fig)
        if os.path.exists(tmp):
            os.remove(tmp)
    return path


def save_trajectories_png(
    path: str | Path,
    env: Any,
    trajectories: torch.Tensor,
    goals: torch.Tensor | None = None,
    title: str | None = None,
    waypoints: torch.Tensor | None = None,
) -> Path:
    """Draws trajectories of goal features ``[B, T, goal_dim]`` (and goals ``[B, goal_dim]``,
    planned waypoints ``[B, K, goal_dim]``).

    Each trajectory starts with a dot and ends with a square; goals are crosses of the
    same colour, waypoints small dots on a dotted line.
    """
    fig, ax = plt.subplots(figsize=(6, 6))
    env.plot_background(ax)
    paths = env.goal_plot_xy(trajectories.detach().cpu()).numpy()
    colours = plt.cm.tab20(torch.linspace(0, 1, max(len(paths), 1)).numpy())
    for colour, xy in zip(colours, paths):
        ax.plot(xy[:, 0], xy[:, 1], color=colour, lw=1.2)
        ax.plot(xy[0, 0], xy[0, 1], "o", color=colour, ms=4)
        ax.plot(xy[-1, 0], xy[-1, 1], "s", color=colour, ms=4)
    if goals is not None:
        targets = env.goal_plot_xy(goals.detach().cpu()).numpy()
        ax.scatter(targets[:, 0], targets[:, 1], c=colours[: len(targets)], marker="x", s=60)
    if waypoints is not None:
        plans = env.goal_plot_xy(waypoints.detach().cpu()).numpy()
        for colour, xy in zip(colours, plans):
            ax.plot(xy[:, 0], xy[:, 1], ":", marker=".", color=colour, lw=0.8, ms=3, alpha=0.7)
    if title:
        ax.set_title(title)
    return save_figure(fig, path)


def save_trajectories_gif(
    path: str | Path,
    env: Any,
    trajectories: torch.Tensor,
    goals: torch.Tensor | None = None,
    title: str | None = None,
    frames: int = 30,
    fps: int = 10,
    size: float = 4.0,
    dpi: int = 60,
) -> Path:
    """Animates trajectories of goal features ``[B, T, goal_dim]`` as a GIF (matplotlib's
    ``PillowWriter``), written atomically: each episode's path grows step by step toward its
    goal (``goals`` ``[B, goal_dim]``, crosses of the same colour), ``frames`` frames spread
    over the ``T`` steps.

    Example:
        >>> import tempfile
        >>> from agrl.envs import DiffDriveEnv
        >>> from agrl.envs.plotting import save_trajectories_gif
        >>> env = DiffDriveEnv(num_envs=4)
        >>> rollout = env.rollout(20, break_when_any_done=False)
        >>> out = tempfile.mkdtemp() + "/episodes.gif"
        >>> save_trajectories_gif(out, env, rollout["achieved_goal"], frames=4).name
        'episodes.gif'
    """
    from matplotlib.animation import FuncAnimation, PillowWriter

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    paths = env.goal_plot_xy(trajectories.detach().cpu()).numpy()
    steps = paths.shape[1]
    shown = torch.linspace(1, steps, min(frames, steps)).round().long().unique().tolist()
    fig, ax = plt.subplots(figsize=(size, size))
    env.plot_background(ax)
    ax.set_axis_off()  # every frame is drawn twice: ticks would cost most of the time
    colours = plt.cm.tab20(torch.linspace(0, 1, max(len(paths), 1)).numpy())
    if goals is not None:
        targets = env.goal_plot_xy(goals.detach().cpu()).numpy()
        ax.scatter(targets[:, 0], targets[:, 1], c=colours[: len(targets)], marker="x", s=30)
    lines = [ax.plot([], [], color=c, lw=1.0)[0] for c in colours[: len(paths)]]
    heads = [ax.plot([], [], "o", color=c, ms=3)[0] for c in colours[: len(paths)]]
    if title:
        ax.set_title(title, fontsize="small")

    def draw(step: int) -> list:
        for line, head, xy in zip(lines, heads, paths):
            line.set_data(xy[:step, 0], xy[:step, 1])
            head.set_data(xy[step - 1 : step, 0], xy[step - 1 : step, 1])
        return [*lines, *heads]

    animation = FuncAnimation(fig, draw, frames=shown, blit=False)
    # Pillow picks the format from the name: the temp file ends with .gif too.
    handle, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=".gif")
    os.close(handle)
    try:
        animation.save(tmp, writer=PillowWriter(fps=fps), dpi=dpi)
        os.replace(tmp, path)
    finally:
        plt.close(fig)
        if os.path.exists(tmp):
            os.remove(tmp)
    return path


def save_points_png(
    path: str | Path,
    env: Any,
    points: dict[str, torch.Tensor],
    title: str | None = None,
) -> Path:
    """Scatters named sets of goal features over the env's goal space (one panel each)."""
    fig, axes = plt.subplots(1, len(points), figsize=(6 * len(points), 6), squeeze=False)
    for ax, (name, goals) in zip(axes[0], points.items()):
        env.plot_background(ax)
        xy = env.goal_plot_xy(goals.detach().cpu()).numpy()
        ax.scatter(xy[:, 0], xy[:, 1], s=4, c="tab:green", alpha=0.7)
        ax.set_title(f"{name} ({len(xy)} points)")
    if title:
        fig.suptitle(title)
    return save_figure(fig, path)
