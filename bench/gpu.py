"""What a CUDA GPU buys agrl against the CPU of the same machine, measured in one run.

Three measurements, each on the CPU and on CUDA:

- **env steps/s** of the batched mobile robot (:class:`agrl.envs.DiffDriveEnv`, the ``dv``
  robot of the built-in maps on ``dots``) at N = 65,536 robots: ``env.step`` on random
  actions drawn beforehand on the env's device (robot-steps per second);
- **TD3 updates/s** at batch 4096: :class:`agrl.modules.TD3Update` on the networks of
  :func:`agrl.modules.make_td3_actor_critic` (actor 64-64, critics 256-256; observation 4 +
  goal 2, action 2), on a replay batch already on the device, as ``bench/td3_updates.py``
  builds it;
- **the wall-clock of** ``agrl run`` (explore, discover, learn on ``dots`` with the default
  config and small budgets, meant to take 1-2 minutes on the CPU of a 16-core machine): the
  real command in a subprocess (``python -m agrl run device=...``) with the per-stage
  seconds of its summary. One run per device: a run takes minutes, and its start-up
  (imports, CUDA's initialisation) is part of what a user waits for. A run stopped at its
  time limit (200 s, so that the whole script stays under 8 minutes) is said in a line and
  left out of the table.

For the first two, CUDA is synchronised before every clock read; each is warmed up, each
repetition is sized from a probe to last about ``--seconds``, the CPU and CUDA repetitions
alternate (load from other processes hits both alike) and the median over ``--reps`` is
printed. The ratio is cuda/cpu: above 1 CUDA does more per second; for the wall-clock, below
1 CUDA finishes sooner. The CPU legs use torch's default threads (every core).

Without a CUDA device it says so in one line and exits with status 0 (``make bench`` runs
every script here); ``--cpu-only`` then times the CPU legs alone. ``--quick`` is a smoke run:
short repetitions and a tiny ``agrl run``.

Usage: ``python bench/gpu.py [--quick] [--cpu-only] [--reps 5] [--seconds 1.0]``
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import torch
from td3_updates import replay_batch  # this folder's TD3 benchmark: the same replay batch

from agrl.envs import DiffDriveEnv
from agrl.modules import TD3Update, make_td3_actor_critic

NUM_ROBOTS = 65_536
TD3_BATCH = 4096
OBS_DIM, GOAL_DIM = 4, 2
# The default pipeline (Go-Explore, VAE, TD3 on dots) with budgets meant to take 1-2 minutes
# on 16 CPU cores: learning's 51,200 frames after the warm-up make 2,560 updates of batch 1024.
RUN_BUDGETS = [
    "explore.env_steps=500000",
    "goal_space.train.epochs=300",
    "learn.env_steps=115200",
]
QUICK_RUN_BUDGETS = [
    "env.max_steps=50",
    "explore.env_steps=6400",
    "explore.explore_steps=50",
    "goal_space.train.epochs=3",
    "learn.env_steps=3200",
    "learn.num_envs=32",
    "learn.warmup_frames=1600",
    "learn.batch_size=256",
    "learn.eval_targets=16",
    "learn.buffer_size=20000",
    "env.waypoints.enabled=false",
]
# Seconds an agrl run may take: the whole script stays under 8 minutes on a GPU machine.
RUN_TIMEOUT, QUICK_RUN_TIMEOUT = 200.0, 100.0
STAGE_LINE = re.compile(r"^(explore|discover|learn)\s+ran\s+([0-9.]+)", re.M)


def synchronizer(device: torch.device) -> Callable[[], None]:
    """What makes the device's queued work finish before a clock is read."""
    return torch.cuda.synchronize if device.type == "cuda" else lambda: None


def cpu_name() -> str:
    """The CPU's model name (Linux), else what the platform reports."""
    try:
        with open("/proc/cpuinfo") as info:
            for line in info:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


class EnvSteps:
    """``DiffDriveEnv.step`` of ``NUM_ROBOTS`` robots on one device."""

    units = NUM_ROBOTS  # robot-steps per env step

    def __init__(self, device: torch.device) -> None:
        self.env = DiffDriveEnv(
            num_envs=NUM_ROBOTS, map="dots", max_steps=10**9, action="dv", device=device
        )
        generator = torch.Generator(device=device).manual_seed(0)
        shape = (NUM_ROBOTS, 2)
        self.actions = [
            torch.rand(shape, generator=generator, device=device) * 2 - 1 for _ in range(16)
        ]
        self.sync = synchronizer(device)

    def __call__(self, steps: int) -> float:
        """The seconds of ``steps`` env steps from a reset."""
        td = self.env.reset()
        self.sync()
        start = time.perf_counter()
        for i in range(steps):
            td.set("action", self.actions[i % len(self.actions)])
            td = self.env.step(td)["next"]
        self.sync()
        return time.perf_counter() - start


class TD3Updates:
    """``TD3Update`` calls at batch ``TD3_BATCH`` on one device."""

    units = 1

    def __init__(self, device: torch.device) -> None:
        spec = DiffDriveEnv(num_envs=1, device=device).action_spec
        actor, critic = make_td3_actor_critic(OBS_DIM, GOAL_DIM, spec, device=device)
        self.update = TD3Update(actor, critic, spec)
        self.batch = replay_batch(TD3_BATCH, device)
        self.sync = synchronizer(device)

    def __call__(self, steps: int) -> float:
        """The seconds of ``steps`` updates."""
        self.sync()
        start = time.perf_counter()
        for _ in range(steps):
            self.update(self.batch)
        self.sync()
        return time.perf_counter() - start


def interleaved_medians(
    timers: dict[str, EnvSteps | TD3Updates], reps: int, seconds: float, warmup: int
) -> dict[str, float]:
    """Each timer's median rate (units per second) over ``reps`` repetitions of about
    ``seconds``, after ``warmup`` untimed steps and a probe of a few steps that sizes the
    repetitions; the timers' repetitions alternate."""
    steps = {}
    for name, timer in timers.items():
        timer(warmup)
        probe = 3
        steps[name] = max(2, round(seconds * probe / timer(probe)))
    rates: dict[str, list[float]] = {name: [] for name in timers}
    for _ in range(reps):
        for name, timer in timers.items():
            rates[name].append(steps[name] * timer.units / timer(steps[name]))
    return {name: statistics.median(values) for name, values in rates.items()}


def time_agrl_run(device: str, budgets: list[str], timeout: float) -> dict[str, float]:
    """The wall-clock of ``agrl run device=DEVICE`` with ``budgets`` (a subprocess of the
    CLI, in a temporary run directory and stage cache) and its stages' seconds; nothing
    when it runs past ``timeout`` seconds (said in a line)."""
    with tempfile.TemporaryDirectory(prefix="agrl-gpu-bench-") as scratch:
        env = {**os.environ, "AGRL_CACHE_DIR": str(Path(scratch) / "cache"), "TQDM_DISABLE": "1"}
        env.setdefault("MUJOCO_GL", "egl")
        command = [sys.executable, "-m", "agrl", "run", f"run_dir={Path(scratch) / 'run'}"]
        command += [f"device={device}", "cache=false", *budgets]
        start = time.perf_counter()
        try:
            done = subprocess.run(command, capture_output=True, text=True, env=env, timeout=timeout)
        except subprocess.TimeoutExpired:
            print(f"agrl run device={device}: stopped after {timeout:.0f} s", flush=True)
            return {}
        seconds = time.perf_counter() - start
    if done.returncode != 0:
        tail = (done.stderr or done.stdout).strip().splitlines()[-1:] or ["(no output)"]
        sys.exit(f"bench/gpu.py: agrl run device={device} failed ({done.returncode}): {tail[0]}")
    stages = {f"  {name} s": float(value) for name, value in STAGE_LINE.findall(done.stdout)}
    return {"agrl run wall-clock s": seconds, **stages}


def print_row(name: str, values: dict[str, float], devices: list[str]) -> None:
    """One line of the table: the value on each device, then cuda/cpu when both ran."""
    nan = float("nan")
    cells = [f"{values.get(device, nan):>12.4g}" for device in devices]
    if len(devices) == 2:
        cells.append(f"{values.get('cuda', nan) / values.get('cpu', nan):>12.3g}")
    print(f"{name:<40}" + "".join(cells), flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a smoke run (about a minute)")
    parser.add_argument("--cpu-only", action="store_true", help="the CPU legs alone")
    parser.add_argument("--reps", type=int, default=None, help="repetitions (default 5, quick 3)")
    parser.add_argument(
        "--seconds", type=float, default=None, help="seconds per repetition (1, quick 0.2)"
    )
    args = parser.parse_args()
    began = time.perf_counter()
    if not args.cpu_only and not torch.cuda.is_available():
        print(
            "bench/gpu.py: no CUDA device here (torch.cuda.is_available() is False); "
            "--cpu-only times the CPU legs alone"
        )
        return
    reps = args.reps or (3 if args.quick else 5)
    seconds = args.seconds or (0.2 if args.quick else 1.0)
    warmup = 3 if args.quick else 10
    budgets = QUICK_RUN_BUDGETS if args.quick else RUN_BUDGETS
    timeout = QUICK_RUN_TIMEOUT if args.quick else RUN_TIMEOUT
    devices = ["cpu"] + ([] if args.cpu_only else ["cuda"])

    threads = f"{os.cpu_count()} cores, torch {torch.get_num_threads()} threads"
    print(f"torch {torch.__version__}; cpu: {cpu_name()} ({threads})")
    if not args.cpu_only:
        gpu = torch.cuda.get_device_properties(0)
        memory = f"{gpu.total_memory / 2**30:.0f} GiB"
        print(f"cuda: {gpu.name} ({memory}, CUDA {torch.version.cuda})")
    print(f"agrl run budgets: {' '.join(budgets)}")
    columns = [*devices, *(["cuda/cpu"] if len(devices) == 2 else [])]
    print(f"{'measurement':<40}" + "".join(f"{column:>12}" for column in columns), flush=True)
    for name, timer in (
        (f"DiffDriveEnv robot-steps/s (N={NUM_ROBOTS:,})", EnvSteps),
        (f"TD3Update updates/s (batch {TD3_BATCH})", TD3Updates),
    ):
        timers = {device: timer(torch.device(device)) for device in devices}
        print_row(name, interleaved_medians(timers, reps, seconds, warmup), devices)
    runs = {device: time_agrl_run(device, budgets, timeout) for device in devices}
    for name in dict.fromkeys(key for run in runs.values() for key in run):
        values = {device: run[name] for device, run in runs.items() if name in run}
        print_row(name, values, devices)
    print(f"bench/gpu.py: {time.perf_counter() - began:.0f} s in all")


if __name__ == "__main__":
    main()
