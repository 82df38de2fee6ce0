"""Occupancy maps of the differential-drive robot: built-in geometry, image files, clearance.

A map is a 600 x 600 grid of pixels (1 unit = 1 pixel), ``True`` = obstacle. Pixel
``(row, col)`` is the point ``(x=col, y=row)``. Collision checks of the robot's disk use a
*clearance grid* over unit cells ``[c, c+1) x [r, r+1)``: a cell is blocked when some point in
it is within ``radius`` of an obstacle pixel, so a robot whose centre lies in a free cell is
provably at least ``radius`` away from every obstacle, wherever it lies in the cell.

Example:
    >>> from agrl.envs.maps import OccupancyMap
    >>> grid = OccupancyMap.from_spec("dots", robot_radius=10.0)
    >>> bool(grid.is_free_xy(500.0, 500.0)), round(grid.obstacle_fraction, 2)
    (True, 0.42)
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from PIL import Image, UnidentifiedImageError
from scipy import ndimage

WORLD_SIZE = 600
BUILTIN_MAPS = ("dots", "maze", "alley_right")

# Geometry measured from the original experiments' PBM maps;
# the images themselves are drawn by `builtin_obstacles`, not copied.
_DOTS_FREE_BOX = ((27, 563), (42, 552))  # (x range, y range), inclusive pixel indices
_DOTS_DISCS = ((126, 105), (503, 118), (356, 195), (85, 254), (427, 373), (185, 395), (336, 500))
_DOTS_DISC_RADIUS = 54
_ALLEY_FREE_BOX = ((500, 549), (17, 584))
_MAZE_FREE_ROWS = (  # (first row, last row, first free x, last free x)
    (47, 48, 522, 547),
    (49, 209, 499, 547),
    (210, 219, 499, 586),
    (220, 262, 430, 586),
    (263, 387, 549, 586),
    (388, 447, 509, 586),
    (448, 520, 509, 562),
)


def builtin_obstacles(name: str) -> np.ndarray:
    """Draws a built-in map from its geometry: a ``[600, 600]`` bool array, True = obstacle.

    Args:
        name: one of ``"dots"``, ``"maze"``, ``"alley_right"``.
    """
    rows, cols = np.mgrid[0:WORLD_SIZE, 0:WORLD_SIZE]
    obstacles = np.ones((WORLD_SIZE, WORLD_SIZE), dtype=bool)
    if name == "dots":
        (x0, x1), (y0, y1) = _DOTS_FREE_BOX
        obstacles[y0 : y1 + 1, x0 : x1 + 1] = False
        for cx, cy in _DOTS_DISCS:
            obstacles |= (cols - cx) ** 2 + (rows - cy) ** 2 <= _DOTS_DISC_RADIUS**2
    elif name == "alley_right":
        (x0, x1), (y0, y1) = _ALLEY_FREE_BOX
        obstacles[y0 : y1 + 1, x0 : x1 + 1] = False
    elif name == "maze":
        for y0, y1, x0, x1 in _MAZE_FREE_ROWS:
            obstacles[y0 : y1 + 1, x0 : x1 + 1] = False
    else:
        raise ValueError(f"unknown built-in map {name!r}; choose one of {BUILTIN_MAPS}")
    return obstacles


def builtin_map_path(name: str) -> Path:
    """Path of the PBM file shipped for a built-in map (drawn by :func:`builtin_obstacles`)."""
    if name not in BUILTIN_MAPS:
        raise ValueError(f"unknown built-in map {name!r}; choose one of {BUILTIN_MAPS}")
    return Path(str(resources.files("agrl.envs") / "assets" / "maps" / f"{name}.pbm"))


def write_pbm(obstacles: np.ndarray, path: str | Path) -> None:
    """Writes an obstacle grid as a binary PBM (black = obstacle)."""
    Image.fromarray(~obstacles).convert("1").save(path, format="PPM")


def load_obstacles(map_spec: str | Path) -> np.ndarray:
    """Loads a map: a built-in name or an image file (PBM, PNG, ...; dark pixels = obstacle).

    A square image of another size is rescaled (nearest neighbour) to 600 x 600; any other
    shape is rejected.

    Raises:
        ValueError: unknown name, unreadable file, non-square image.
    """
    spec = str(map_spec)
    if spec in BUILTIN_MAPS:
        path = builtin_map_path(spec)
    else:
        path = Path(spec).expanduser()
        if not path.is_file():
            raise ValueError(
                f"map {spec!r} is neither a built-in map {BUILTIN_MAPS} nor an existing image file"
            )
    try:
        with Image.open(path) as image:
            gray = np.asarray(image.convert("L"))
    except (UnidentifiedImageError, OSError) as error:
        raise ValueError(f"map file {str(path)!r} is not a readable image: {error}") from error
    height, width = gray.shape
    if height != width:
        raise ValueError(
            f"map file {str(path)!r} is {width} x {height} pixels: it must be square "
            f"(it is scaled to {WORLD_SIZE} x {WORLD_SIZE})"
        )
    if height != WORLD_SIZE:
        resized = Image.fromarray(gray).resize((WORLD_SIZE, WORLD_SIZE), Image.NEAREST)
        gray = np.asarray(resized)
    return gray < 128


def _clearance_kernel(radius: float) -> torch.Tensor:
    """Offsets (di, dj) of obstacle pixels that block the unit cell at (0, 0)."""
    reach = radius + math.sqrt(0.5)  # farthest point of a unit cell from its centre
    pad = math.ceil(reach)
    offsets = torch.arange(-pad, pad + 1, dtype=torch.float64)
    di, dj = torch.meshgrid(offsets, offsets, indexing="ij")
    return ((dj - 0.5) ** 2 + (di - 0.5) ** 2 <= reach**2).float()


def blocked_cells(obstacles: np.ndarray, radius: float) -> np.ndarray:
    """Unit cells where a disk of ``radius`` centred anywhere in the cell may touch an obstacle.

    Outside the map counts as obstacle, so free cells are at least ``radius`` inside the map.
    """
    kernel = _clearance_kernel(radius)
    pad = kernel.shape[0] // 2
    grid = torch.from_numpy(obstacles.astype(np.float32))[None, None]
    grid = F.pad(grid, (pad, pad, pad, pad), value=1.0)
    hits = F.conv2d(grid, kernel[None, None])[0, 0]
    return (hits > 0).numpy()


@dataclass(frozen=True)
class OccupancyMap:
    """A loaded map with what the robot needs: obstacles, blocked cells, reachable cells.

    Attributes:
        obstacles: ``[600, 600]`` bool, True = obstacle pixel.
        blocked: ``[600, 600]`` bool, True = a robot centre in this cell would collide.
        reachable: ``[600, 600]`` bool, free cells connected to the start cell.
        start: the start pose ``(x, y, theta)``.
        robot_radius: the disk radius used for ``blocked``.
    """

    obstacles: np.ndarray
    blocked: np.ndarray
    reachable: np.ndarray
    start: tuple[float, float, float]
    robot_radius: float

    @classmethod
    def from_spec(
        cls,
        map_spec: str | Path,
        robot_radius: float,
        start: tuple[float, float, float] | None = None,
    ) -> OccupancyMap:
        """Loads ``map_spec`` and derives its clearance and reachable space.

        Args:
            map_spec: built-in name or image path.
            robot_radius: radius of the robot's disk.
            start: start pose; defaults to the built-in map's (500, 500, 0) on ``dots``,
                (510, 100, 0) elsewhere.

        Raises:
            ValueError: bad map, or a start pose where the robot's disk overlaps an obstacle.
        """
        if start is None:
            start = (500.0, 500.0, 0.0) if str(map_spec) == "dots" else (510.0, 100.0, 0.0)
        if len(start) != 3 or not all(math.isfinite(float(v)) for v in start):
            raise ValueError(f"start pose must be three finite numbers (x, y, theta), got {start}")
        start = tuple(float(v) for v in start)
        obstacles = load_obstacles(map_spec)
        blocked, reachable = _derived_grids(obstacles.tobytes(), float(robot_radius), start)
        return cls(obstacles, blocked, reachable, start, float(robot_radius))

    def is_free_xy(self, x: float, y: float) -> bool:
        """Whether a robot centred at (x, y) is collision-free."""
        if not (0 <= x < WORLD_SIZE and 0 <= y < WORLD_SIZE):
            return False
        return not self.blocked[int(y), int(x)]

    @property
    def obstacle_fraction(self) -> float:
        """Fraction of the image that is obstacle."""
        return float(self.obstacles.mean())


@functools.lru_cache(maxsize=16)
def _derived_grids(
    obstacle_bytes: bytes, radius: float, start: tuple[float, float, float]
) -> tuple[np.ndarray, np.ndarray]:
    """Blocked and reachable cells, cached because many envs share a map."""
    obstacles = np.frombuffer(obstacle_bytes, dtype=bool).reshape(WORLD_SIZE, WORLD_SIZE)
    blocked = blocked_cells(obstacles, radius)
    x, y = start[0], start[1]
    inside = 0 <= x < WORLD_SIZE and 0 <= y < WORLD_SIZE
    if not inside or blocked[int(y), int(x)]:
        raise ValueError(
            f"start pose {start} puts the robot (radius {radius}) inside or against an obstacle "
            "or outside the 600 x 600 map"
        )
    labels, _ = ndimage.label(~blocked)
    reachable = labels == labels[int(y), int(x)]
    blocked.setflags(write=False)
    reachable.setflags(write=False)
    return blocked, reachable
