"""Pictures of the differential-drive robot's maps: the map image and robots drawn on it."""

from __future__ import annotations

import numpy as np
import torch
from PIL import Image, ImageDraw

from agrl.envs.maps import OccupancyMap

_OBSTACLE = (0, 0, 0)
_UNREACHABLE = (200, 200, 200)
_FREE = (255, 255, 255)
_ROBOT = (30, 90, 200)
_GOAL = (220, 30, 30)


def map_image(grid: OccupancyMap) -> np.ndarray:
    """RGB ``[600, 600, 3]`` uint8: obstacles black, free space unreachable from the start grey."""
    image = np.empty((*grid.obstacles.shape, 3), dtype=np.uint8)
    image[:] = _UNREACHABLE
    image[grid.reachable] = _FREE
    image[grid.obstacles] = _OBSTACLE
    return image


def render_robots(
    grid: OccupancyMap,
    states: torch.Tensor,
    goals: torch.Tensor | None = None,
    radius: float = 10.0,
) -> np.ndarray:
    """The map with each robot pose ``[N, 3]`` as a disk with a heading line, goals as crosses."""
    image = Image.fromarray(map_image(grid))
    draw = ImageDraw.Draw(image)
    for x, y, theta in states.detach().cpu().tolist():
        draw.ellipse((x - radius, y - radius, x + radius, y + radius), outline=_ROBOT, width=2)
        tip = (x + radius * np.cos(theta), y + radius * np.sin(theta))
        draw.line(((x, y), tip), fill=_ROBOT, width=2)
    if goals is not None:
        for x, y in goals.detach().cpu().reshape(-1, 2).tolist():
            draw.line(((x - 5, y - 5), (x + 5, y + 5)), fill=_GOAL, width=2)
            draw.line(((x - 5, y + 5), (x + 5, y - 5)), fill=_GOAL, width=2)
    return np.asarray(image)
