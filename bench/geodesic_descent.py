"""Whether the distance through explored space is a potential without local minima on a map.

The geodesic levers of ``learn`` (``learn.geodesic=shaping|reward``) pay a learner for
lowering ``d(s, g)``, the archive planner's distance through explored space
(:meth:`agrl.modules.ArchivePlanner.distances`). That only helps where lowering ``d`` leads
to the goal. This check walks a holonomic point from the env's start to each held-out target
(``learn.eval_targets`` of them, ``learn.eval_seed``'s), taking at every step the free move of
``--step`` map units (16 headings, or staying) that lowers the distance most, and prints the
share of walks that end within ``learn.success_threshold``: for the archive distance with the
env's clearance cost, without it, and for the straight distance (the baseline: what a reward
of the straight distance leads to). No robot dynamics and no learning: the distances alone.

The archive is that of ``agrl explore`` with the same overrides (computed once, then cached).

Usage: ``python bench/geodesic_descent.py [--step 5] [--steps 200] [hydra overrides ...]``,
e.g. ``python bench/geodesic_descent.py env=diffdrive_maze``.
"""

from __future__ import annotations

import argparse
import math
import subprocess
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

import torch
from omegaconf import OmegaConf

from agrl.factories import make_env, make_planner
from agrl.modules import CellArchive

HEADINGS = 16


def descend(
    distance: Callable[[torch.Tensor, torch.Tensor], torch.Tensor],
    env,
    start: torch.Tensor,
    targets: torch.Tensor,
    step: float,
    steps: int,
) -> torch.Tensor:
    """Final distances to ``targets`` of greedy walks from ``start`` on ``distance``."""
    angles = torch.arange(HEADINGS) * 2 * math.pi / HEADINGS
    moves = torch.cat((torch.zeros(1, 2), step * torch.stack((angles.cos(), angles.sin()), -1)))
    position = start.expand(len(targets), 2).clone()
    for _ in range(steps):
        candidates = position[:, None] + moves
        poses = torch.cat((candidates, torch.zeros(*candidates.shape[:2], 1)), -1)
        free = env.is_valid_state(poses.reshape(-1, 3)).reshape(candidates.shape[:2])
        to_go = distance(candidates, targets[:, None].expand_as(candidates))
        best = torch.where(free, to_go, torch.inf).argmin(-1)
        position = candidates[torch.arange(len(targets)), best]
    return (position - targets).norm(dim=-1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--step", type=float, default=5.0, help="map units per move")
    parser.add_argument("--steps", type=int, default=200, help="moves per walk")
    args, overrides = parser.parse_known_args()
    with tempfile.TemporaryDirectory() as tmp:
        run_dir = Path(tmp) / "explore"
        agrl = [sys.executable, "-m", "agrl", "explore", f"run_dir={run_dir}", *overrides]
        subprocess.run(agrl, check=True, stdout=subprocess.DEVNULL)
        cfg = OmegaConf.load(run_dir / "config.yaml")
        archive = CellArchive.load(run_dir / "archive")
    if cfg.env.name != "diffdrive":
        raise SystemExit(f"env.name={cfg.env.name!r}: this check walks 2-D maps (diffdrive)")
    env = make_env(cfg.env, 1)
    generator = torch.Generator().manual_seed(cfg.learn.eval_seed)
    targets = env.sample_valid_goals(cfg.learn.eval_targets, generator).float()
    start = torch.tensor(list(cfg.env.start), dtype=torch.float32)[:2]
    waypoints = cfg.env.waypoints
    distances = {
        f"archive distance, clearance weight {waypoints.clearance_weight:g}": make_planner(
            waypoints, archive.goals
        ).distances,
        "archive distance, clearance weight 0": make_planner(
            OmegaConf.merge(waypoints, {"clearance_weight": 0.0}), archive.goals
        ).distances,
        "straight distance (baseline)": lambda a, b: (a - b).norm(dim=-1),
    }
    print(
        f"{cfg.env.map}: {len(targets)} targets from {cfg.env.start[:2]}, "
        f"{len(archive.goals)} archive cells, moves of {args.step:g} x {args.steps}"
    )
    print(f"{'distance':<40} {'reached':>8} {'median final distance':>22}")
    for name, distance in distances.items():
        final = descend(distance, env, start, targets, args.step, args.steps)
        reached = (final <= cfg.learn.success_threshold).float().mean() * 100
        print(f"{name:<40} {reached:>7.1f}% {final.median():>22.1f}")


if __name__ == "__main__":
    main()
