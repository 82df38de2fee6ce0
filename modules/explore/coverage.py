"""How much of an env's valid goal space a set of goal features covers.

The env splits its valid space into coverage bins (10 x 10 unit bins of the reachable free
space on the robot, height bins along the arm's capsule) and says how much of the space each
bin holds; a bin is covered when at least one valid goal lies in it. Coverage weighs bins
by their share of the space, so that a bin holding a 1-unit sliver of free space behind an
obstacle counts for what it is; the plain fraction of bins is reported beside it.

Example:
    >>> import torch
    >>> from agrl.envs import DiffDriveEnv
    >>> from agrl.modules import measure_coverage
    >>> env = DiffDriveEnv()
    >>> goals = env.sample_valid_goals(100_000, torch.Generator().manual_seed(0))
    >>> measure_coverage(env, goals).coverage > 0.99
    True
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch


@dataclass(frozen=True)
class Coverage:
    """Coverage of the env's valid goal space.

    Attributes:
        coverage: share of the valid space lying in covered bins (bins weighted by space).
        bin_coverage: fraction of the bins that are covered (unweighted).
        covered_cells: number of covered bins.
        total_cells: number of bins of the env's valid space.
        points: number of goals measured.
        valid_fraction: fraction of the goals that are valid states of the env.
    """

    coverage: float
    bin_coverage: float
    covered_cells: int
    total_cells: int
    points: int
    valid_fraction: float


def cell_weights(env: Any) -> torch.Tensor:
    """The env's share of valid space per coverage bin (uniform when it does not say)."""
    weights = getattr(env, "coverage_cell_weights", None)
    if weights is None:
        return torch.full((env.num_coverage_cells,), 1.0 / env.num_coverage_cells)
    return weights


def measure_coverage(env: Any, goals: torch.Tensor) -> Coverage:
    """Coverage of ``goals`` ``[M, goal_dim]`` over ``env.coverage_cells`` bins."""
    cells = env.coverage_cells(goals)
    valid = cells >= 0
    covered = torch.unique(cells[valid])
    total = int(env.num_coverage_cells)
    weights = cell_weights(env)
    return Coverage(
        coverage=float(weights[covered.to(weights.device)].sum()),
        bin_coverage=len(covered) / total,
        covered_cells=len(covered),
        total_cells=total,
        points=len(goals),
        valid_fraction=float(valid.float().mean()) if len(goals) else 0.0,
    )
