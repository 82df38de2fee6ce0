"""Coverage of Go-Explore against the random walk from the start, same run, same settings.

For each env, two GoExploreCollector runs with the same seed and settings (64 envs,
``explore_steps`` 100, ``repeat_action_prob`` 0.98): Go-Explore (frontier cell selection)
and the random walk from the start (``StartOnlySelector``: every iteration starts again from
the start state, nothing is returned to). Each run goes once to the largest budget; at every
budget mark it reads, over the cells found within the first ``mark`` env steps (their
``found_at``), their number, their coverage (``measure_coverage``: the area-weighted share
of the valid space, and the plain fraction of coverage bins hit), and the collection
wall-clock up to the mark (interpolated between the two iterations around it; coverage
measurements are not timed).

Envs: DiffDriveEnv ``dots`` (start (500, 500, 0), 200 steps) and ``maze`` (start
(510, 100, 0), 130 steps) with DistanceCellRule(5.0) at 50k / 200k / 1M env steps; the arm
(BatchedArmEnv, 32 bins along the capsule height) with a joint-space DistanceCellRule at
50k / 200k / 500k env steps.

Goals: Go-Explore covers >= 99% of the reachable dots space with <= 1M env steps in <= 60 s,
and beats the random walk at every budget.

Run: ``.venv/bin/python bench/explore_coverage.py`` (about 70 s on 2 busy cores; ``--quick``
for budgets up to 200k only; ``--threads 0`` for torch's default thread count).
"""

from __future__ import annotations

import argparse
import os
import time
from dataclasses import dataclass

import torch
from torchrl.envs import EnvBase

from agrl.envs import BatchedArmEnv, DiffDriveEnv
from agrl.modules import (
    CellArchive,
    CellSelector,
    DistanceCellRule,
    FrontierSelector,
    GoExploreCollector,
    StartOnlySelector,
    measure_coverage,
)

NUM_ENVS = 64
EXPLORE_STEPS = 100
REPEAT_ACTION_PROB = 0.98
ROBOT_THRESHOLD = 5.0
DOTS_COVERAGE_GOAL = 0.99
DOTS_STEPS_GOAL = 1_000_000
DOTS_SECONDS_GOAL = 60.0


@dataclass(frozen=True)
class Mark:
    """What a run had reached after ``env_steps`` env steps."""

    env_steps: int
    cells: int
    coverage: float
    bin_coverage: float
    seconds: float


def explore(
    env: EnvBase, selector: CellSelector, threshold: float, budgets: list[int], seed: int
) -> list[Mark]:
    """One run up to ``max(budgets)`` env steps; the archive and clock at each budget."""
    start = time.perf_counter()
    collector = GoExploreCollector(
        env,
        CellArchive(DistanceCellRule(threshold)),
        selector,
        explore_steps=EXPLORE_STEPS,
        total_frames=max(budgets),
        repeat_action_prob=REPEAT_ACTION_PROB,
        seed=seed,
    )
    pending = sorted(budgets)
    marks: list[Mark] = []

    def read(budget: int, seconds: float) -> None:
        archive = collector.archive
        goals = archive.goals[archive.data["found_at"] <= budget]
        coverage = measure_coverage(env, goals)
        marks.append(Mark(budget, len(goals), coverage.coverage, coverage.bin_coverage, seconds))

    elapsed, previous_frames, previous_elapsed = 0.0, 0, 0.0
    for _ in collector:
        elapsed += time.perf_counter() - start
        while pending and collector.frames >= pending[0]:
            share = (pending[0] - previous_frames) / (collector.frames - previous_frames)
            read(pending.pop(0), previous_elapsed + share * (elapsed - previous_elapsed))
        previous_frames, previous_elapsed = collector.frames, elapsed
        start = time.perf_counter()
    # A budget that is not a multiple of the env count ends less than one step of all envs short.
    for budget in pending:
        read(budget, elapsed)
    return marks


def verdict(ok: bool) -> str:
    return "ok" if ok else "BELOW"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="budgets up to 200k env steps")
    parser.add_argument("--seed", type=int, default=0, help="seed of every run")
    parser.add_argument(
        "--arm-threshold",
        type=float,
        default=0.15,
        help="DistanceCellRule threshold of the arm, in joint space (rad)",
    )
    parser.add_argument(
        "--arm-threads",
        type=int,
        default=1,
        help="MuJoCo threads of the arm (0 = every core; on a shared machine 1 is faster)",
    )
    parser.add_argument(
        "--threads",
        type=int,
        default=1,
        help="torch intra-op threads (0 = torch's default); the collector's tensors are small, "
        "and on a shared machine more threads wait on each other",
    )
    args = parser.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    robot_budgets = [50_000, 200_000] if args.quick else [50_000, 200_000, 1_000_000]
    arm_budgets = [50_000, 200_000] if args.quick else [50_000, 200_000, 500_000]
    envs: list[tuple[str, EnvBase, float, list[int]]] = [
        ("dots", DiffDriveEnv(NUM_ENVS, map="dots"), ROBOT_THRESHOLD, robot_budgets),
        (
            "maze",
            DiffDriveEnv(NUM_ENVS, map="maze", start=(510.0, 100.0, 0.0), max_steps=130),
            ROBOT_THRESHOLD,
            robot_budgets,
        ),
        (
            "arm",
            BatchedArmEnv(NUM_ENVS, num_threads=args.arm_threads),
            args.arm_threshold,
            arm_budgets,
        ),
    ]
    load = " ".join(f"{value:.2f}" for value in os.getloadavg())
    print(
        f"torch {torch.__version__}, {torch.get_num_threads()} threads, {os.cpu_count()} CPUs, "
        f"load average {load}"
    )
    print(
        f"{NUM_ENVS} envs, explore_steps {EXPLORE_STEPS}, repeat_action_prob "
        f"{REPEAT_ACTION_PROB}, seed {args.seed}; cells: DistanceCellRule({ROBOT_THRESHOLD}) "
        f"on the robot, DistanceCellRule({args.arm_threshold}) rad on the arm"
    )
    print("coverage: area-weighted share of the valid space (bins: fraction of bins covered)")
    print()
    header = (
        f"{'env':<5} {'env steps':>10} | {'Go-Explore (frontier)':^31} | "
        f"{'random walk from start':^31} | beats"
    )
    columns = f"{'cells':>6} {'coverage':>8} {'bins':>6} {'wall s':>7}"
    print(header)
    print(f"{'':<5} {'':>10} | {columns} | {columns} |")
    print("-" * len(header))
    all_beat = True
    dots_final: Mark | None = None
    for name, env, threshold, budgets in envs:
        ours = explore(env, FrontierSelector(), threshold, budgets, args.seed)
        walk = explore(env, StartOnlySelector(), threshold, budgets, args.seed)
        env.close()
        for mine, theirs in zip(ours, walk, strict=True):
            beats = mine.coverage > theirs.coverage
            all_beat &= beats
            cells = [
                f"{m.cells:>6} {m.coverage:>8.2%} {m.bin_coverage:>6.1%} {m.seconds:>7.1f}"
                for m in (mine, theirs)
            ]
            print(f"{name:<5} {mine.env_steps:>10,} | {cells[0]} | {cells[1]} | {verdict(beats)}")
        if name == "dots" and ours[-1].env_steps == DOTS_STEPS_GOAL:
            dots_final = ours[-1]
    print()
    load = " ".join(f"{value:.2f}" for value in os.getloadavg())
    print(f"load average after the runs: {load}")
    goal = (
        f"Go-Explore covers >= {DOTS_COVERAGE_GOAL:.0%} of the reachable dots space with "
        f"<= {DOTS_STEPS_GOAL:,} env steps in <= {DOTS_SECONDS_GOAL:.0f} s"
    )
    if dots_final is None:
        print(f"goal: {goal}: not measured (--quick stops at 200k env steps)")
    else:
        met = dots_final.coverage >= DOTS_COVERAGE_GOAL and dots_final.seconds <= DOTS_SECONDS_GOAL
        print(
            f"goal: {goal}: {dots_final.coverage:.2%} in {dots_final.seconds:.1f} s {verdict(met)}"
        )
    print(f"goal: Go-Explore beats the random walk at every budget: {verdict(all_beat)}")


if __name__ == "__main__":
    main()
