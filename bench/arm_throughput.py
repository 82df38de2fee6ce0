"""Transitions per second of the batched arm against TorchRL's SerialEnv and raw MuJoCo.

Measured in the same run, on the same machine:
  * BatchedArmEnv(N): N arms stepped by MuJoCo's batch thread pool, on every core and on one
    thread (on a machine shared with other jobs one thread can be the faster);
  * SerialEnv(N) of ArmEnv: N dm_control environments behind DMControlWrapper, one by one;
  * mj_step on one MjData with a constant command: the single-thread physics limit.
Both envs run ``env.rollout`` with uniform random actions (auto-reset at the time limit).
The goal is BatchedArmEnv >= 20x SerialEnv at N = 64; with C cores the physics allows about
C * mj_step / SerialEnv.

Run: ``.venv/bin/python bench/arm_throughput.py`` (``--num-envs``, ``--steps``, ``--repeats``).
"""

from __future__ import annotations

import argparse
import os
import time

import mujoco
import torch
from torchrl.envs import SerialEnv

from agrl.envs.arm_env import ArmEnv
from agrl.envs.arm_model import Q0, load_model
from agrl.envs.batched_arm_env import BatchedArmEnv


class RandomActions:
    """A policy replaying pre-drawn uniform actions, so that the envs, not sampling, are timed."""

    def __init__(self, batch_size: torch.Size, length: int = 256, seed: int = 0) -> None:
        generator = torch.Generator().manual_seed(seed)
        self.actions = torch.rand(length, *batch_size, 7, generator=generator) * 2 - 1
        self.calls = 0

    def __call__(self, tensordict):
        self.calls += 1
        return tensordict.set("action", self.actions[self.calls % len(self.actions)])


def env_rate(env, steps: int, repeats: int) -> float:
    """Best transitions/s of ``env.rollout(steps)`` over ``repeats`` runs (after a warm-up)."""
    policy = RandomActions(env.batch_size)
    env.rollout(10, policy, break_when_any_done=False)
    best = 0.0
    for _ in range(repeats):
        start = time.perf_counter()
        env.rollout(steps, policy, break_when_any_done=False)
        best = max(best, env.batch_size.numel() * steps / (time.perf_counter() - start))
    return best


def mj_step_rate(steps: int, repeats: int) -> float:
    """Best mj_step calls/s on one MjData of the arm's model, one thread."""
    model = load_model()
    data = mujoco.MjData(model)
    data.qpos[:] = Q0
    data.ctrl[:] = 0.1 * model.actuator_ctrlrange[:, 1]
    best = 0.0
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(steps):
            mujoco.mj_step(model, data)
        best = max(best, steps / (time.perf_counter() - start))
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--num-envs", type=int, default=64)
    parser.add_argument("--steps", type=int, default=400, help="rollout steps, BatchedArmEnv")
    parser.add_argument("--serial-steps", type=int, default=50, help="rollout steps, SerialEnv")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    n = args.num_envs
    cores = os.cpu_count()

    batched = env_rate(BatchedArmEnv(num_envs=n), args.steps, args.repeats)
    batched_one = env_rate(BatchedArmEnv(num_envs=n, num_threads=1), args.steps, args.repeats)
    serial_env = SerialEnv(n, ArmEnv)
    serial = env_rate(serial_env, args.serial_steps, args.repeats)
    serial_env.close()
    raw = mj_step_rate(20000, args.repeats)

    print(f"arm throughput, N = {n}, {cores} cores (transitions/s, best of {args.repeats})")
    print(f"  BatchedArmEnv({n}), {cores} threads  {batched:12.4g}")
    print(f"  BatchedArmEnv({n}), 1 thread   {batched_one:12.4g}")
    print(f"  SerialEnv({n}) of ArmEnv      {serial:12.4g}")
    print(f"  mj_step, one MjData           {raw:12.4g}")
    ratio = max(batched, batched_one) / serial
    print(f"  BatchedArmEnv / SerialEnv     {ratio:12.1f}x  (goal >= 20x)")
    print(f"  physics limit {cores} x mj_step / SerialEnv {cores * raw / serial:8.1f}x")


if __name__ == "__main__":
    main()
