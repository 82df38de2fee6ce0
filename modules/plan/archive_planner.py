"""Waypoints to a far target, planned through the states exploration reached.

The policy learned on prior goals reaches targets in line of sight, but most targets on
``dots`` (about 75 %) need a detour around an obstacle. The
exploration archive is a dense set of reachable goal features; linking the cells closer than
``link_radius`` makes a graph whose edges stay in explored space, and its shortest path from
the robot to the target goes around the obstacles without the planner knowing the map
(in the spirit of search on the replay buffer, Eysenbach et al., 2019). Edges through sparsely
explored cells cost more: cells at the border of explored space lie against obstacles, and a
path hugging them makes the robot scrape along. The path is cut into
waypoints ``spacing`` apart along its length, the last one the target itself, for a
:class:`~agrl.modules.WaypointGoals` transform to hand to the policy one after the other.

Example:
    >>> import torch
    >>> from agrl.modules import ArchivePlanner
    >>> # explored states around a square obstacle [1, 3] x [1, 3]
    >>> grid = torch.cartesian_prod(torch.arange(0.0, 4.5, 0.5), torch.arange(0.0, 4.5, 0.5))
    >>> free = ~((grid > 1) & (grid < 3)).all(-1)
    >>> planner = ArchivePlanner(grid[free], link_radius=0.6, spacing=1.0)
    >>> waypoints = planner.plan(torch.tensor([[0.0, 2.0]]), torch.tensor([[4.0, 2.0]]))
    >>> waypoints.shape[-1], waypoints[0, -1].tolist()
    (2, [4.0, 2.0])
    >>> bool((waypoints[0, :, 1] - 2).abs().max() >= 1)  # around the obstacle, not through it
    True
"""

from __future__ import annotations

import numpy as np
import torch
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree

MAX_TABLE_CELLS = 20_000  # all-pairs tables: cells^2 int32 or float32 (1.6 GB at 20k)
DISTANCE_ROWS = 1024  # sources per Dijkstra call: its float64 rows are cast in chunks
DISTANCE_NEIGHBOURS = 4  # cells nearest each end of a pair that `distances` may leave through


class ArchivePlanner:
    """Shortest paths over the graph of archive goal features closer than ``link_radius``.

    Args:
        points: the archive's goal features ``[cells, goal_dim]`` (in goal-feature units).
        link_radius: cells closer than this are linked (a few times the archive's cell size,
            so the links follow explored space and do not jump over obstacles).
        spacing: path length between consecutive waypoints.
        clearance_radius: the density of a cell is its number of neighbours within this
            distance, relative to the 90th percentile over the archive (capped at 1).
        clearance_weight: an edge costs its length times
            ``1 + clearance_weight * (1 - mean density of its two cells) ** 2``; 0: plain
            shortest paths.

    Raises:
        ValueError: fewer than two points, a non-finite point, a non-positive radius or
            spacing, or a negative ``clearance_weight``.
    """

    def __init__(
        self,
        points: torch.Tensor,
        link_radius: float,
        spacing: float,
        clearance_radius: float = 15.0,
        clearance_weight: float = 5.0,
    ) -> None:
        if points.ndim != 2 or len(points) < 2:
            raise ValueError(f"points must be [cells >= 2, goal_dim], got {tuple(points.shape)}")
        if not torch.isfinite(points).all():
            raise ValueError("points hold non-finite goal features")
        radii = {
            "link_radius": link_radius,
            "spacing": spacing,
            "clearance_radius": clearance_radius,
        }
        for name, value in radii.items():
            if not value > 0:
                raise ValueError(f"{name} must be positive, got {value!r}")
        if not clearance_weight >= 0:
            raise ValueError(f"clearance_weight must be >= 0, got {clearance_weight!r}")
        self.points = points.detach().double().cpu().numpy()
        self.spacing = float(spacing)
        self.link_radius = float(link_radius)
        self._cells = torch.from_numpy(self.points).float()
        self._tree = cKDTree(self.points)
        links = self._tree.sparse_distance_matrix(
            self._tree, float(link_radius), output_type="coo_matrix"
        )
        counts = self._tree.query_ball_point(
            self.points, float(clearance_radius), return_length=True
        )
        density = np.minimum(counts / np.quantile(counts, 0.9), 1.0)
        edge_density = 0.5 * (density[links.row] + density[links.col])
        cost = links.data * (1.0 + clearance_weight * (1.0 - edge_density) ** 2)
        self._graph = coo_matrix((cost, (links.row, links.col)), shape=links.shape).tocsr()
        self._next_hop: torch.Tensor | None = None
        self._distance: torch.Tensor | None = None

    def _node_paths(self, starts: np.ndarray, targets: np.ndarray) -> list[np.ndarray]:
        """Archive cells from the cell nearest each start to the one nearest its target."""
        _, start_nodes = self._tree.query(starts)
        _, target_nodes = self._tree.query(targets)
        sources, source_row = np.unique(start_nodes, return_inverse=True)
        _, predecessors = dijkstra(
            self._graph, directed=False, indices=sources, return_predecessors=True
        )
        paths = []
        for row, start, node in zip(source_row, start_nodes, target_nodes, strict=True):
            path = [node]
            while path[-1] != start and predecessors[row, path[-1]] >= 0:
                path.append(predecessors[row, path[-1]])
            # A target outside the start's component: head straight for it.
            paths.append(np.array(path[::-1]) if path[-1] == start else np.array([], int))
        return paths

    def _cut(self, polyline: np.ndarray) -> np.ndarray:
        """Points ``spacing`` apart along ``polyline`` (its first point excluded, last kept)."""
        lengths = np.linalg.norm(np.diff(polyline, axis=0), axis=-1)
        along = np.concatenate(([0.0], np.cumsum(lengths)))
        marks = np.arange(self.spacing, along[-1], self.spacing)
        marks = np.append(marks, along[-1])
        return np.stack([np.interp(marks, along, dim) for dim in polyline.T], axis=-1)

    def _check_table_size(self, method: str) -> None:
        cells = len(self.points)
        if cells > MAX_TABLE_CELLS:
            raise ValueError(
                f"{method} tabulates all pairs of the {cells} archive cells; at most "
                f"{MAX_TABLE_CELLS} fit in memory (use a coarser archive cell)"
            )

    def _next_hop_table(self) -> torch.Tensor:
        """``[cells, cells]``: the cell after ``i`` on the shortest path from ``i`` to ``j``
        (-1 where ``j`` is unreachable from ``i``), computed once (all-pairs Dijkstra)."""
        if self._next_hop is None:
            self._check_table_size("next_waypoints")
            _, predecessors = dijkstra(self._graph, directed=False, return_predecessors=True)
            # The graph is undirected: the cell before i on the path from j to i is the cell
            # after i on the path from i to j.
            table = torch.from_numpy(np.ascontiguousarray(predecessors.T))
            self._next_hop = table.clamp_(min=-1)
        return self._next_hop

    def _distance_table(self) -> torch.Tensor:
        """``[cells, cells]`` float32: the cost of the shortest path between two cells; pairs
        in different components of the graph get the largest finite cost (so a distance
        stays finite, and no pair seems nearer than one that is connected)."""
        if self._distance is None:
            self._check_table_size("distances")
            cells = len(self.points)
            table = np.empty((cells, cells), dtype=np.float32)
            for first in range(0, cells, DISTANCE_ROWS):
                rows = np.arange(first, min(first + DISTANCE_ROWS, cells))
                table[rows] = dijkstra(self._graph, directed=False, indices=rows)
            finite = np.isfinite(table)
            table[~finite] = table[finite].max()
            self._distance = torch.from_numpy(table)
        return self._distance

    @torch.no_grad()
    def distances(self, starts: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
        """The distance through explored space from each start to its target, ``[...]``.

        The shortest of the ways that go straight from the start to one of its
        ``DISTANCE_NEIGHBOURS`` nearest archive cells, along the shortest path through the
        archive's cells to one of the target's nearest cells, and straight on to the
        target; for two points closer than ``link_radius`` (or whose nearest cell is the
        same), their straight distance if that is shorter. With ``clearance_weight=0`` the
        path's cost is its length; otherwise links along the borders of explored space count
        more. All pairs of cells are tabulated on the first call (``cells^2`` float32), so
        every later call is a look-up.

        Leaving through the nearest cell alone would make a distance with local minima
        (stepping into the next cell's region can cost more than the step gains), where a
        descent on it, or shaping with it, stalls; leaving through the best of a few nearest
        cells smooths them out (``bench/geodesic_descent.py`` checks a map for them).

        Args:
            starts: goal features ``[..., goal_dim]``.
            targets: goal features of the same shape.
        """
        distance, _ = self._shortest_ways(starts, targets)
        return distance.reshape(starts.shape[:-1]).to(device=targets.device, dtype=targets.dtype)

    @torch.no_grad()
    def distances_and_directions(
        self, starts: torch.Tensor, targets: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """:meth:`distances`, and the unit vector from each start along the first leg of its
        way (to the archive cell it leaves through, or to the target when it goes straight),
        ``[..., goal_dim]``: the direction the distance falls fastest in, from the same
        look-up (zero where a start sits on that point).

        Args:
            starts: goal features ``[..., goal_dim]``.
            targets: goal features of the same shape.
        """
        distance, first = self._shortest_ways(starts, targets)
        leg = first - starts.detach().reshape(first.shape).cpu().float()
        direction = leg / leg.norm(dim=-1, keepdim=True).clamp(min=1e-6)
        like = {"device": targets.device, "dtype": targets.dtype}
        return distance.reshape(starts.shape[:-1]).to(**like), direction.reshape(starts.shape).to(
            **like
        )

    def _shortest_ways(
        self, starts: torch.Tensor, targets: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Flat ``[n]`` distances and ``[n, goal_dim]`` first points of the ways of
        :meth:`distances` (float32, on the CPU)."""
        if starts.shape != targets.shape or starts.shape[-1] != self.points.shape[-1]:
            raise ValueError(
                f"starts {tuple(starts.shape)} and targets {tuple(targets.shape)} must have "
                f"one shape [..., {self.points.shape[-1]}]"
            )
        table = self._distance_table()
        k = min(DISTANCE_NEIGHBOURS, len(self.points))
        flat_starts = starts.detach().reshape(-1, starts.shape[-1]).cpu().float()
        flat_targets = targets.detach().reshape(-1, targets.shape[-1]).cpu().float()
        start_gap, start_cells = self._nearest(flat_starts, k)
        target_gap, target_cells = self._nearest(flat_targets, k)
        through = (
            start_gap[:, :, None]
            + table[start_cells[:, :, None], target_cells[:, None, :]]
            + target_gap[:, None, :]
        )
        shortest, way = through.flatten(1).min(dim=1)
        leaving = start_cells.gather(1, (way // k)[:, None]).squeeze(1)
        first = self._cells[leaving]
        straight = (flat_starts - flat_targets).norm(dim=-1)
        near = (straight <= self.link_radius) | (start_cells[:, 0] == target_cells[:, 0])
        goes_straight = near & (straight <= shortest)
        distance = torch.where(goes_straight, straight, shortest)
        first = torch.where(goes_straight[:, None], flat_targets, first)
        return distance, first

    @property
    def diameter(self) -> float:
        """The longest shortest path between two cells (tabulated on the first call)."""
        return float(self._distance_table().max())

    def _nearest(self, points: torch.Tensor, k: int) -> tuple[torch.Tensor, torch.Tensor]:
        """The ``k`` archive cells nearest each point: distances ``[n, k]`` float32 and
        indices ``[n, k]``, nearest first."""
        gaps, cells = self._tree.query(points.double().numpy(), k=k)
        gaps, cells = np.asarray(gaps).reshape(len(points), k), np.asarray(cells)
        cells = cells.reshape(len(points), k)
        return torch.from_numpy(gaps).float(), torch.from_numpy(cells).long()

    @torch.no_grad()
    def next_waypoints(self, starts: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
        """The first waypoint of each start's path to its target, ``[n, goal_dim]``.

        The archive cell at which the shortest path from the cell nearest the start to the
        cell nearest the target has run ``spacing`` (its edge lengths, not their cost); the
        target itself where that path is shorter or does not exist. Unlike :meth:`plan`,
        which plans once for a whole episode, this answers any state and target pair by
        table look-ups (all pairs are tabulated on the first call: ``cells^2`` int32).

        Args:
            starts: goal features of the start states ``[n, goal_dim]``.
            targets: targets ``[n, goal_dim]``.
        """
        self._check_pairs(starts, targets)
        table = self._next_hop_table()
        points = torch.as_tensor(self.points, dtype=targets.dtype)
        _, start_cells = self._tree.query(starts.detach().double().cpu().numpy())
        _, target_cells = self._tree.query(targets.detach().double().cpu().numpy())
        cell = torch.as_tensor(start_cells, dtype=torch.long)
        target_cell = torch.as_tensor(target_cells, dtype=torch.long)
        travelled = (starts.detach().cpu() - points[cell]).norm(dim=-1)
        reachable = (table[cell, target_cell] >= 0) | (cell == target_cell)
        walking = reachable & (cell != target_cell) & (travelled < self.spacing)
        while walking.any():
            after = table[cell, target_cell].long().clamp(min=0)
            step = (points[after] - points[cell]).norm(dim=-1)
            travelled = torch.where(walking, travelled + step, travelled)
            cell = torch.where(walking, after, cell)
            walking &= (cell != target_cell) & (travelled < self.spacing)
        at_target = ~reachable | (cell == target_cell)
        waypoints = torch.where(at_target[:, None], targets.detach().cpu(), points[cell])
        return waypoints.to(targets.device)

    def _check_pairs(self, starts: torch.Tensor, targets: torch.Tensor) -> None:
        if starts.shape != targets.shape or starts.shape[-1] != self.points.shape[-1]:
            raise ValueError(
                f"starts {tuple(starts.shape)} and targets {tuple(targets.shape)} must both be "
                f"[n, {self.points.shape[-1]}]"
            )

    @torch.no_grad()
    def plan(self, starts: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
        """Waypoints from each start to its target ``[n, K, goal_dim]``.

        Paths shorter than the longest are padded with their target, so each row ends with
        its target repeated.

        Args:
            starts: goal features of the start states ``[n, goal_dim]``.
            targets: targets ``[n, goal_dim]``.
        """
        self._check_pairs(starts, targets)
        start_np = starts.detach().double().cpu().numpy()
        target_np = targets.detach().double().cpu().numpy()
        rows = []
        for start, target, nodes in zip(
            start_np, target_np, self._node_paths(start_np, target_np), strict=True
        ):
            polyline = np.concatenate(([start], self.points[nodes], [target]))
            rows.append(self._cut(polyline))
        length = max(len(row) for row in rows)
        padded = np.stack(
            [np.concatenate((r, np.repeat(r[-1:], length - len(r), 0))) for r in rows]
        )
        return torch.as_tensor(padded, dtype=targets.dtype, device=targets.device)
