"""How Go-Explore maps visited states to archive cells: a grid, or a distance threshold.

A cell rule looks at goal features only. Given the archive's goals and a batch of candidate
goals, it says which archive cell each candidate falls in (``-1`` when none) and which
candidates open new cells.

Example:
    >>> import torch
    >>> from agrl.modules.explore.cell_rules import DistanceCellRule
    >>> rule = DistanceCellRule(threshold=5.0)
    >>> archive = torch.tensor([[0.0, 0.0]])
    >>> matched, new = rule.assign(archive, torch.tensor([[1.0, 0.0], [9.0, 0.0], [10.0, 0.0]]))
    >>> matched.tolist(), new.tolist()
    ([0, -1, -1], [1])
"""

from __future__ import annotations

import abc
import itertools
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch

_EXACT = "donot_use_mm_for_euclid_dist"  # the matmul form loses ~1e-4 units: thresholds drift
_HASHED_MAX_DIM = 3  # up to this goal dimension, neighbour boxes beat a scan of the archive


class CellRule(abc.ABC):
    """Maps candidate goals to archive cells."""

    @abc.abstractmethod
    def assign(
        self, archive_goals: torch.Tensor, candidates: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Cells of candidates.

        Args:
            archive_goals: ``[C, goal_dim]`` goals of the archived cells.
            candidates: ``[M, goal_dim]`` goals of newly visited states, in visit order.

        Returns:
            ``matched`` ``[M]``: the archive cell credited with each candidate's visit, -1
            when it is near no archived cell;
            ``new`` ``[K]``: indices of the candidates that open a new cell each (earliest
            visit first), so that no two of them, nor any of them and the archive, share a cell.
        """

    @abc.abstractmethod
    def spec(self) -> dict[str, Any]:
        """A JSON-serialisable description, inverse of :func:`make_cell_rule`."""


class GridCellRule(CellRule):
    """One cell per box of a regular grid over the goal features.

    Args:
        cell_size: box side, one value for all dimensions or one per dimension.
    """

    def __init__(self, cell_size: float | Sequence[float]) -> None:
        sizes = [cell_size] if isinstance(cell_size, int | float) else list(cell_size)
        if not sizes or any(float(s) <= 0 for s in sizes):
            raise ValueError(f"grid cell_size must be positive, got {cell_size}")
        self.cell_size = [float(s) for s in sizes]

    def _coords(self, goals: torch.Tensor) -> torch.Tensor:
        size = torch.tensor(self.cell_size, device=goals.device, dtype=goals.dtype)
        if size.numel() not in (1, goals.shape[-1]):
            raise ValueError(
                f"grid cell_size has {size.numel()} values for {goals.shape[-1]}-D goal features"
            )
        return torch.floor(goals / size).long()

    def assign(
        self, archive_goals: torch.Tensor, candidates: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        coords = torch.cat((self._coords(archive_goals), self._coords(candidates)))
        _, cell_id = torch.unique(coords, dim=0, return_inverse=True)
        archived, fresh = cell_id[: len(archive_goals)], cell_id[len(archive_goals) :]
        cells = int(cell_id.max()) + 1 if len(cell_id) else 0
        owner = torch.full((cells,), -1, device=coords.device)
        owner[archived] = torch.arange(len(archive_goals), device=coords.device)
        matched = owner[fresh]
        # The first candidate of each unarchived cell opens it.
        unmatched = (matched < 0).nonzero().squeeze(-1)
        return matched, unmatched[_first_of_each(fresh[unmatched])]

    def spec(self) -> dict[str, Any]:
        return {"kind": "grid", "cell_size": self.cell_size}


class DistanceCellRule(CellRule):
    """A state opens a new cell when it is at least ``threshold`` away from every archived one.

    The original AGRL datasets are consistent with ``threshold = 5`` units on the robot.
    Two states in one box of side ``threshold / sqrt(dim)`` are closer than the threshold, so
    a candidate sharing such a box with an archived state is settled without any distance
    computation (and credited to that state); only the others, near the explored frontier,
    are compared with the archive exactly.
    """

    def __init__(self, threshold: float, chunk: int = 4096) -> None:
        if threshold <= 0:
            raise ValueError(f"distance threshold must be positive, got {threshold}")
        self.threshold = float(threshold)
        self.chunk = chunk

    def _boxes(self, goals: torch.Tensor) -> torch.Tensor:
        return torch.floor(goals / (self.threshold / goals.shape[-1] ** 0.5)).long()

    def _nearest(
        self, archive_goals: torch.Tensor, candidates: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Distance to, and index of, the nearest archived goal for each candidate.

        Exact below the threshold only: a candidate with no archived goal closer than the
        threshold may get any distance >= threshold (and index -1).
        """
        if len(archive_goals) == 0 or len(candidates) == 0:
            inf = torch.full((len(candidates),), float("inf"), device=candidates.device)
            return inf, torch.full((len(candidates),), -1, device=candidates.device)
        if candidates.shape[-1] <= _HASHED_MAX_DIM:
            return self._nearest_hashed(archive_goals, candidates)
        parts = [
            torch.cdist(block, archive_goals, compute_mode=_EXACT).min(dim=1)
            for block in candidates.split(self.chunk)  # bounds the [chunk, C] distance matrix
        ]
        return torch.cat([p.values for p in parts]), torch.cat([p.indices for p in parts])

    def _nearest_hashed(
        self, archive_goals: torch.Tensor, candidates: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """:meth:`_nearest` through boxes of side ``threshold``: an archived goal closer than
        the threshold to a candidate lies in the candidate's box or in one of its
        ``3^dim - 1`` neighbours, so only those are compared (3^dim boxes of a few goals)."""
        archive_box = torch.floor(archive_goals / self.threshold).long()
        candidate_box = torch.floor(candidates / self.threshold).long()
        low = torch.minimum(archive_box.min(0).values, candidate_box.min(0).values) - 1
        extent = torch.maximum(archive_box.max(0).values, candidate_box.max(0).values) - low + 2
        stride = torch.cumprod(torch.cat((extent.new_ones(1), extent[:-1])), 0)
        order = ((archive_box - low) * stride).sum(-1).argsort()
        keys = ((archive_box[order] - low) * stride).sum(-1)
        offsets = torch.tensor(
            list(itertools.product((-1, 0, 1), repeat=candidates.shape[-1])), device=keys.device
        )
        neighbours = (((candidate_box - low)[:, None] + offsets) * stride).sum(-1)  # [M, 3^d]
        first = torch.searchsorted(keys, neighbours)
        count = torch.searchsorted(keys, neighbours, right=True) - first
        slot = torch.arange(max(int(count.max()), 1), device=keys.device)
        taken = (slot < count[..., None]).flatten(1)  # [M, 3^d * most goals in one box]
        cell = order[(first[..., None] + slot).clamp(max=len(order) - 1)].flatten(1)
        distance = (archive_goals[cell] - candidates[:, None]).norm(dim=-1)
        distance = distance.masked_fill(~taken, float("inf"))
        values = distance.min(1).values
        # The lowest index among equally near goals, as the cdist path's min returns.
        none = len(archive_goals)
        nearest = cell.masked_fill(distance != values[:, None], none).min(1).values
        return values, torch.where(torch.isfinite(values), nearest, -1)

    def assign(
        self, archive_goals: torch.Tensor, candidates: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        archived = len(archive_goals)
        boxes = torch.cat((self._boxes(archive_goals), self._boxes(candidates)))
        _, box_id = torch.unique(boxes, dim=0, return_inverse=True)
        owner = torch.full((int(box_id.max()) + 1,), -1, device=boxes.device)
        owner[box_id[:archived]] = torch.arange(archived, device=boxes.device)
        candidate_box = box_id[archived:]
        matched = owner[candidate_box]
        rest = (matched < 0).nonzero().squeeze(-1)
        distance, nearest = self._nearest(archive_goals, candidates[rest])
        near = distance < self.threshold
        matched[rest[near]] = nearest[near]
        pool = rest[~near]
        if len(pool) == 0:
            return matched, pool
        # Greedy in visit order among the far candidates: keep one unless an earlier kept one
        # is closer than the threshold (a sequential rule; the pairwise matrix makes it cheap).
        pairwise = torch.cdist(candidates[pool], candidates[pool], compute_mode=_EXACT)
        close = (pairwise < self.threshold).cpu().numpy()
        keep = np.zeros(len(pool), dtype=bool)
        for i in range(len(pool)):
            keep[i] = not close[i, :i][keep[:i]].any()
        return matched, pool[torch.from_numpy(keep).to(pool.device)]

    def spec(self) -> dict[str, Any]:
        return {"kind": "distance", "threshold": self.threshold}


def _first_of_each(ids: torch.Tensor) -> torch.Tensor:
    """Positions of the first occurrence of each distinct id, in increasing order."""
    _, first = np.unique(ids.cpu().numpy(), return_index=True)
    return torch.from_numpy(np.sort(first)).to(ids.device)


def make_cell_rule(spec: dict[str, Any]) -> CellRule:
    """Builds a rule from ``{"kind": "grid", "cell_size": ...}`` or ``{"kind": "distance",
    "threshold": ...}`` (what :meth:`CellRule.spec` returns, or a config group)."""
    kind = spec.get("kind")
    if kind == "grid":
        return GridCellRule(spec["cell_size"])
    if kind == "distance":
        return DistanceCellRule(spec["threshold"])
    raise ValueError(f"unknown cell rule kind {kind!r}: expected 'grid' or 'distance'")
