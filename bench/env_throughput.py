"""Throughput of DiffDriveEnv.step against a bare-torch step of the same robot, same run.

The bare-torch step is what a hand-written vectorised env computes per step with no TorchRL
and no TensorDict: the same kinematics (5 sub-steps, clearance-grid collision undo), the
policy observation and the time-limit flag. Its rate is the physical limit of the env.
Repetitions alternate between the two so that machine noise hits both alike.

Both action modes (``wheels`` and ``dv``) are measured.

Run: ``python bench/env_throughput.py`` (``make bench``). Prints transitions/s and the ratio.
"""

from __future__ import annotations

import argparse
import itertools
import time

import torch

from agrl.envs import ACTION_MODES, DiffDriveEnv
from agrl.envs.diffdrive import pose_observation


def bare_torch_rate(env: DiffDriveEnv, actions: list[torch.Tensor], steps: int) -> float:
    pose = env.reset()["state"].clone()
    step_count = torch.zeros(pose.shape[0], 1, dtype=torch.int64)
    start = time.perf_counter()
    for i in range(steps):
        pose = env.kinematics.step(pose, actions[i % len(actions)])
        observation = pose_observation(pose)
        step_count = step_count + 1
        truncated = step_count >= env.max_steps
    del observation, truncated
    return steps * pose.shape[0] / (time.perf_counter() - start)


def env_rate(env: DiffDriveEnv, actions: list[torch.Tensor], steps: int) -> float:
    td = env.reset()
    start = time.perf_counter()
    for i in range(steps):
        td.set("action", actions[i % len(actions)])
        td = env.step(td)["next"]
    return steps * env.batch_size[0] / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[1, 64, 4096])
    parser.add_argument("--seconds", type=float, default=1.0, help="target time per repetition")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--actions", nargs="+", default=list(ACTION_MODES), choices=ACTION_MODES)
    args = parser.parse_args()
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads, CPU")
    print(f"{'action':>6} {'N':>6} {'bare torch /s':>14} {'DiffDriveEnv /s':>16} {'ratio':>6}")
    for action, n in itertools.product(args.actions, args.sizes):
        env = DiffDriveEnv(num_envs=n, map="dots", max_steps=10**9, action=action)
        generator = torch.Generator().manual_seed(0)
        actions = [torch.rand(n, 2, generator=generator) * 2 - 1 for _ in range(64)]
        steps = max(20, int(args.seconds * 2e6 / (n + 200)))  # rough per-step cost model
        bare_torch_rate(env, actions, steps // 10)  # warm-up
        env_rate(env, actions, steps // 10)
        bare, wrapped = [], []
        for _ in range(args.repeats):
            bare.append(bare_torch_rate(env, actions, steps))
            wrapped.append(env_rate(env, actions, steps))
        best_bare, best_env = max(bare), max(wrapped)
        ratio = best_env / best_bare
        print(f"{action:>6} {n:>6} {best_bare:>14.3e} {best_env:>16.3e} {ratio:>6.2f}")


if __name__ == "__main__":
    main()
