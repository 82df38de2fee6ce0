"""Recipe jobs per hour through each multirun launcher, and each launcher's overhead per job.

One small recipe (``mobile_continuous_vs_discrete``: 2 configurations x ``--seeds`` seeds,
budgets of seconds, ``cache=false``) runs through ``agrl recipe`` once per launcher, as a
user types it, each in a fresh directory:

- ``basic``: Hydra's own launcher, the jobs one after another in the command's process (the
  reference without a launcher: one import of agrl for all jobs);
- ``joblib``: agrl's default, 2 local processes at once (``n_jobs=2``);
- ``submitit_local``: submitit's local executor, one pickled process per job, every job at
  once (submitit has no limit locally);
- ``ray``: a private Ray head on this machine with 2 CPUs, ``num_cpus=1`` per job (2 at
  once). The head starts before the timing, as a cluster's runs before one submits to it.

For each: the wall time of the command (start to exit), jobs per hour (jobs / wall), and the
overhead per job: ``(slots x wall - stage seconds) / jobs``, where the stage seconds are the
durations the jobs' own stage records hold (explore, discover, learn) and ``slots`` the jobs
that can run at once on the machine (1 for basic, else min(2, cores)). It is what each job
costs beyond its stages: processes started, agrl imported, configs composed, jobs pickled,
scheduled and collected, slots left idle. Ratios are against joblib in the same run. On a
machine that other work shares, the numbers move with its load; BLAS runs on one thread in
every job (``OPENBLAS_NUM_THREADS=1``), as torch does (the recipes' ``threads=1``).

Usage: ``python bench/launchers.py [--seeds 2] [--launchers basic joblib submitit_local ray]``
(a launcher whose extra is not installed is skipped).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from agrl.launchers import end_session, local_ray_head, missing_launcher

RECIPE = "mobile_continuous_vs_discrete"
TINY = [
    "experiment=smoke",  # budgets of seconds (agrl/conf/experiment/smoke.yaml)
]
ENV = {**os.environ, "TQDM_DISABLE": "1", "OPENBLAS_NUM_THREADS": "1", "MUJOCO_GL": "egl"}
LAUNCHERS = ("basic", "joblib", "submitit_local", "ray")
SLOTS = 2  # jobs at once: joblib's n_jobs, the Ray head's CPUs


def launch(launcher: str, seeds: int, cwd: Path, extra: list[str], env: dict[str, str]) -> float:
    """Runs the recipe through ``launcher`` in ``cwd``; returns the command's wall seconds."""
    cwd.mkdir(parents=True)
    args = ["recipe", RECIPE, *TINY, f"seed=range(0,{seeds})", f"hydra/launcher={launcher}"]
    agrl = str(Path(sys.executable).with_name("agrl"))
    with open(cwd / "agrl.log", "w") as log:
        start = time.perf_counter()
        command = subprocess.Popen(
            [agrl, *args, *extra],
            cwd=cwd,
            env=env,
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,  # ended whole below, with any job it left
        )
        try:
            code = command.wait(timeout=1800)
        finally:
            wall = time.perf_counter() - start
            end_session(command)
    if code != 0:
        raise RuntimeError(f"{launcher} failed:\n{(cwd / 'agrl.log').read_text()[-3000:]}")
    return wall


def stage_seconds(sweep: Path) -> tuple[int, float]:
    """The jobs of a finished sweep, and the seconds their stages took in all."""
    jobs = sorted(sweep.rglob("eval.json"))
    seconds = sum(
        json.loads(record.read_text())["seconds"]
        for job in jobs
        for record in (job.parent / "stages").glob("*.json")
    )
    return len(jobs), seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=2, help="seeds per configuration")
    parser.add_argument("--launchers", nargs="+", default=list(LAUNCHERS), choices=LAUNCHERS)
    args = parser.parse_args()
    cores = len(os.sched_getaffinity(0))
    rows = {}
    with tempfile.TemporaryDirectory(prefix="agrl-bench-") as tmp:
        for launcher in args.launchers:
            missing = missing_launcher(launcher)
            if missing is not None:
                print(f"{launcher}: skipped ({missing})")
                continue
            cwd = Path(tmp) / launcher
            with contextlib.ExitStack() as stack:
                extra, env = [], ENV
                if launcher == "ray":
                    node = Path(tmp) / "ray_node"
                    node.mkdir()
                    start = time.perf_counter()
                    head = local_ray_head(num_cpus=SLOTS, cwd=node, env=ENV)
                    address, ray_env = stack.enter_context(head)
                    print(f"ray head started in {time.perf_counter() - start:.1f} s (not timed)")
                    env = {**ENV, **ray_env}
                    extra = [
                        f"hydra.launcher.ray.init.address={address}",
                        "hydra.launcher.ray.remote.num_cpus=1",
                    ]
                wall = launch(launcher, args.seeds, cwd, extra, env)
            jobs, seconds = stage_seconds(cwd / "multirun" / RECIPE)
            slots = 1 if launcher == "basic" else min(SLOTS, cores)
            rows[launcher] = (jobs, wall, seconds, (slots * wall - seconds) / jobs, slots)
    base = rows.get("joblib")
    print(f"{RECIPE}, {2 * args.seeds} jobs per launcher, {cores} cores")
    print(
        f"{'launcher':<15}{'jobs':>5}{'wall s':>8}{'jobs/h':>8}{'x joblib':>9}"
        f"{'stage s/job':>12}{'overhead s/job':>15}{'x joblib':>9}{'slots':>6}"
    )
    for launcher, (jobs, wall, seconds, overhead, slots) in rows.items():
        rate = 3600 * jobs / wall
        rate_ratio = f"{rate / (3600 * base[0] / base[1]):.2f}" if base else "-"
        overhead_ratio = f"{overhead / base[3]:.2f}" if base else "-"
        print(
            f"{launcher:<15}{jobs:>5}{wall:>8.1f}{rate:>8.0f}{rate_ratio:>9}"
            f"{seconds / jobs:>12.1f}{overhead:>15.1f}{overhead_ratio:>9}{slots:>6}"
        )


if __name__ == "__main__":
    main()
