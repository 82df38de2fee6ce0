"""The "AGRL-" baseline: states sampled uniformly from the env's state box, no interaction.

It ignores obstacles and constraints on purpose (that is the baseline's flaw the paper
measures) and produces the same :class:`~agrl.modules.CellArchive` as Go-Explore.

Example:
    >>> import torch
    >>> from agrl.envs import DiffDriveEnv
    >>> from agrl.modules import DistanceCellRule, UniformStateSampler
    >>> archive = UniformStateSampler(DiffDriveEnv(), DistanceCellRule(5.0)).sample(
    ...     3717, torch.Generator().manual_seed(0))
    >>> len(archive)
    3717
"""

from __future__ import annotations

from typing import Any

import torch

from agrl.modules.explore.archive import CellArchive
from agrl.modules.explore.cell_rules import CellRule


class UniformStateSampler:
    """Samples ``n`` states with ``env.sample_uniform_states`` into an archive.

    Args:
        env: an agrl env (it provides ``sample_uniform_states(n, generator)``).
        cell_rule: the archive's rule (kept for later additions; the samples are all kept).
    """

    def __init__(self, env: Any, cell_rule: CellRule) -> None:
        self.env = env
        self.cell_rule = cell_rule

    def sample(self, n: int, generator: torch.Generator | None = None) -> CellArchive:
        """An archive of ``n`` uniform states (one cell each)."""
        if n < 1:
            raise ValueError(f"the uniform baseline needs n >= 1 states, got {n}")
        samples = self.env.sample_uniform_states(n, generator)
        archive = CellArchive(self.cell_rule, capacity=n)
        goals = samples.get("achieved_goal")
        archive.add(samples.exclude("achieved_goal"), goals, found_at=0, dedup=False)
        return archive
