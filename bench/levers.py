"""What each learning lever costs: the training loop's env steps per second, against the
authors' recipe measured in the same run, and the env steps each lever gets in equal time.

Every lever is ``experiment=original`` on ``dots`` (the DV robot, posterior goals, the
annealed exp reward, plain TD3 from the fixed start) with its own settings on top, trained
for ``--env-steps`` on one thread (``threads=1``, as the recipes' jobs run), with updates
from the first batch on (``learn.warmup_frames=0``: every batch costs what it costs in a
long run, where the warm-up is about 1 % of the batches). The rate is that of the training
loop alone (``metrics.csv``'s ``seconds``: collection, replay and updates; the evaluation
excluded), so that ``budget x rate / baseline rate`` is the number
of env steps a lever gets in the time the baseline takes for ``--budget``: the equal
wall-clock budgets of a comparison of levers. The exploration and goal space are computed
once and cached for all. The levers' repetitions are interleaved (the order rotates), so
that load from other processes hits all alike, and each rate is the median over them.

Usage: ``python bench/levers.py [--env-steps 38400] [--reps 3] [--budget 1200000]
[--levers NAME ...]``
"""

from __future__ import annotations

import argparse
import csv
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

BASELINE = "original"
LEVERS: dict[str, list[str]] = {  # name -> overrides on top of experiment=original
    BASELINE: [],
    "geodesic shaping": ["learn.geodesic={mode:shaping}"],
    "geodesic reward": ["learn.geodesic={mode:reward}"],
    "geodesic critic, shaping, HuRL 0.5": [
        "learn.critic_geodesic=true",
        "learn.geodesic={mode:shaping,heuristic_lambda:0.5}",
    ],
    "geodesic critic, shaping, HuRL 0.5, lasers, greedy actor": [
        "learn.critic_geodesic=true",
        "learn.geodesic={mode:shaping,heuristic_lambda:0.5}",
        "env.lasers=16",
        "learn.greedy={weight:1.0}",
    ],
    "n-step 5": ["learn.n_step=5"],
    "MRN critic": ["learn.critic=mrn"],
    "LayerNorm critics, 4x updates, batch 128": [
        "learn.critic_layer_norm=true",
        "learn.updates_per_step=0.4",
        "learn.batch_size=128",
    ],
    "actor 256-256": ["learn.actor_hidden=[256,256]"],
    # every learning setting of experiment=direct (the final actor steps come after the loop)
    "experiment direct_learn": [
        "experiment=direct_learn",
        "learn.selection.final_actor_steps=null",
    ],
}


def train(
    name: str, overrides: list[str], env_steps: int, root: Path, rep: int = 0
) -> tuple[float, int]:
    """Trains one lever; returns its training loop's seconds and updates."""
    run_dir = root / f"{name.replace(' ', '_').replace(',', '')}_{rep}"
    args = [
        "run",
        "experiment=original",
        "threads=1",
        f"learn.env_steps={env_steps}",
        f"learn.eval_every={env_steps}",
        f"learn.checkpoint_every={env_steps}",
        "learn.warmup_frames=0",
        f"run_dir={run_dir}",
        *overrides,
    ]
    env = {**os.environ, "TQDM_DISABLE": "1", "AGRL_CACHE_DIR": str(root / "cache")}
    env["OMP_NUM_THREADS"] = env["OPENBLAS_NUM_THREADS"] = "1"
    agrl = str(Path(sys.executable).with_name("agrl"))
    done = subprocess.run([agrl, *args], env=env, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"{name}: agrl run failed\n{done.stderr[-2000:]}")
    with open(run_dir / "metrics.csv") as file:
        last = list(csv.DictReader(file))[-1]
    return float(last["seconds"]), int(float(last["updates"]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env-steps", type=int, default=38400, help="training steps per lever")
    parser.add_argument("--reps", type=int, default=3, help="repetitions of each lever")
    parser.add_argument("--budget", type=int, default=1_200_000, help="the baseline's budget")
    parser.add_argument("--levers", nargs="+", choices=list(LEVERS), default=list(LEVERS))
    args = parser.parse_args()
    names = [BASELINE, *(name for name in args.levers if name != BASELINE)]
    with tempfile.TemporaryDirectory(prefix="agrl-levers-") as tmp:
        train("first", [], 12800, Path(tmp))  # explores and fits the goal space once
        samples: dict[str, list[tuple[float, float]]] = {name: [] for name in names}
        for rep in range(args.reps):
            for name in names[rep % len(names) :] + names[: rep % len(names)]:
                seconds, updates = train(name, LEVERS[name], args.env_steps, Path(tmp), rep)
                samples[name].append((args.env_steps / seconds, updates / seconds))
    rates = {
        name: tuple(statistics.median(column) for column in zip(*values))
        for name, values in samples.items()
    }
    base = rates[BASELINE][0]
    print(
        f"{args.env_steps} env steps per lever, 1 thread, median of {args.reps}; "
        f"equal time: {args.budget} env steps of the baseline"
    )
    print("| lever | env steps/s | updates/s | vs original | env steps in equal time |")
    print("|---|---|---|---|---|")
    for name, (steps, updates) in rates.items():
        ratio = steps / base
        equal = round(args.budget * ratio / 12800) * 12800  # whole batches
        print(f"| {name} | {steps:.0f} | {updates:.0f} | {ratio:.2f}x | {equal} |")


if __name__ == "__main__":
    main()
