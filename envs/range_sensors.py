"""Batched range sensors (fastsim-like lasers) ray-marched on an obstacle grid.

Example:
    >>> import torch
    >>> from agrl.envs.maps import load_obstacles
    >>> from agrl.envs.range_sensors import RangeSensors
    >>> lasers = RangeSensors(torch.from_numpy(load_obstacles("dots")), count=3, max_range=100)
    >>> lasers(torch.tensor([[500.0, 500.0, 0.0]])).shape
    torch.Size([1, 3])
"""

from __future__ import annotations

import math

import torch


class RangeSensors:
    """``count`` rays spread evenly over the robot's front, each the distance to the first
    obstacle pixel along it (``max_range`` when none), sampled every ``resolution`` units.

    Args:
        obstacles: ``[H, W]`` bool obstacle grid (True = obstacle; outside counts as obstacle).
        count: number of rays (>= 1).
        fov_degrees: angular spread of the rays, centred on the heading (one ray: straight ahead).
        max_range: longest measured distance.
        resolution: distance between samples along a ray.
    """

    def __init__(
        self,
        obstacles: torch.Tensor,
        count: int,
        fov_degrees: float = 180.0,
        max_range: float = 100.0,
        resolution: float = 1.0,
    ) -> None:
        if count < 1:
            raise ValueError(f"lasers count must be >= 1, got {count}")
        if max_range <= 0 or resolution <= 0:
            raise ValueError(
                f"laser max_range and resolution must be positive, got {max_range}, {resolution}"
            )
        if not 0 <= fov_degrees <= 360:
            raise ValueError(f"laser fov_degrees must be in [0, 360], got {fov_degrees}")
        self.max_range = float(max_range)
        half = math.radians(fov_degrees) / 2
        self.angles = torch.linspace(-half, half, count) if count > 1 else torch.zeros(1)
        self.distances = torch.arange(1, int(max_range / resolution) + 1) * resolution
        # Pad with obstacle so every sample point indexes inside the grid without clamping.
        self.pad = math.ceil(max_range) + 1
        padded = torch.nn.functional.pad(obstacles.float(), (self.pad,) * 4, value=1.0) > 0
        self.width = padded.shape[1]
        self.hit_flat = padded.flatten()

    def to(self, device: torch.device | str) -> RangeSensors:
        """Moves the grids to ``device`` (in place) and returns self."""
        self.angles = self.angles.to(device)
        self.distances = self.distances.to(device)
        self.hit_flat = self.hit_flat.to(device)
        return self

    @property
    def count(self) -> int:
        """Number of rays."""
        return self.angles.numel()

    def __call__(self, pose: torch.Tensor) -> torch.Tensor:
        """Distances ``[N, count]`` measured from poses ``[N, 3]``."""
        heading = pose[:, 2:3] + self.angles  # [N, K]
        reach = self.distances.view(1, 1, -1)  # [1, 1, S]
        xs = pose[:, 0, None, None] + self.pad + heading.cos()[..., None] * reach
        ys = pose[:, 1, None, None] + self.pad + heading.sin()[..., None] * reach
        hits = self.hit_flat[ys.long() * self.width + xs.long()]  # [N, K, S]
        # A ray's reading is the first sample that hits; rays that never hit read max_range.
        reading = self.distances[hits.float().argmax(-1)]
        return torch.where(hits.any(-1), reading, torch.full_like(reading, self.max_range))
