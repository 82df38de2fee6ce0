"""The dm_control arm task behind TorchRL's ``DMControlWrapper``: one arm, resettable anywhere."""

from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import DMControlWrapper, EnvBase

from agrl.envs.arm_model import NUM_JOINTS, ArmGoalSpace, ArmModel
from agrl.envs.arm_render import render_rgb
from agrl.envs.arm_task import make_arm_environment


def set_arm_specs(env: EnvBase, arm: ArmModel) -> None:
    """Give ``env`` the arm's specs for its batch size (shared by ArmEnv and BatchedArmEnv).

    ``"observation"``, ``"achieved_goal"`` and the restorable ``"qpos"`` are the joint angles,
    bounded by the joint limits; the action is in [-1, 1]^7; the reward is a float32 zero.
    """
    shape = (*env.batch_size, NUM_JOINTS)
    joints = Bounded(
        low=torch.as_tensor(arm.joint_low, dtype=torch.float32).expand(shape),
        high=torch.as_tensor(arm.joint_high, dtype=torch.float32).expand(shape),
        shape=shape,
        dtype=torch.float32,
        device=env.device,
    )
    env.observation_spec = Composite(
        observation=joints.clone(),
        achieved_goal=joints.clone(),
        qpos=joints.clone(),
        shape=env.batch_size,
        device=env.device,
    )
    env.state_spec = Composite(qpos=joints.clone(), shape=env.batch_size, device=env.device)
    env.action_spec = Bounded(
        low=-1.0, high=1.0, shape=shape, dtype=torch.float32, device=env.device
    )
    env.reward_spec = Unbounded(shape=(*env.batch_size, 1), dtype=torch.float32, device=env.device)
    flag = Categorical(2, shape=(*env.batch_size, 1), dtype=torch.bool, device=env.device)
    env.done_spec = Composite(
        done=flag.clone(),
        terminated=flag.clone(),
        truncated=flag.clone(),
        shape=env.batch_size,
        device=env.device,
    )


class ArmEnv(ArmGoalSpace, DMControlWrapper):
    """The 7-DOF arm in the capsule as a dm_control environment behind TorchRL.

    Each step applies the action (in [-1, 1]^7, scaled to the joint velocity limits) as a
    velocity command for 0.01 s; a step that would leave the capsule, turn the end effector
    beyond the orientation tolerance or cross a joint limit is rejected and the arm keeps
    its previous state. Episodes are truncated (``"truncated"`` True, ``"terminated"``
    False) after ``max_steps`` steps. ``reset(td, set_state=True)`` starts from ``td["qpos"]``
    (at rest) instead of Q0.

    Args:
        device: device of the output tensors (MuJoCo runs on the CPU).
        max_steps: episode length.
        capsule_height: length of the capsule's vertical segment (m).
        capsule_radius: capsule radius (m).
        orientation_tolerance: largest end-effector rotation from the start (rad).
        num_threads: MuJoCo threads for the goal-space kinematics; 0 uses every core.

    Example:
        >>> import torch
        >>> from agrl.envs import ArmEnv
        >>> env = ArmEnv(max_steps=10)
        >>> td = env.rollout(10)
        >>> td["next", "truncated"][-1].item()
        True
        >>> start = env.sample_valid_goals(1, torch.Generator().manual_seed(0))[0]
        >>> td = env.reset(env.reset().set("qpos", start), set_state=True)
        >>> torch.equal(td["qpos"], start)
        True
    """

    _supports_set_state = True

    def __init__(
        self,
        *,
        device: torch.device | str = "cpu",
        max_steps: int = 200,
        capsule_height: float = 0.32,
        capsule_radius: float = 0.04,
        orientation_tolerance: float = 0.25,
        num_threads: int = 0,
    ) -> None:
        arm = ArmModel(
            capsule_height, capsule_radius, orientation_tolerance, num_threads=num_threads
        )
        self.arm = arm
        self.max_steps = max_steps
        self.rng = torch.Generator()
        super().__init__(env=make_arm_environment(arm, max_steps=max_steps), device=device)

    def _make_specs(self, env) -> None:
        super()._make_specs(env)
        set_arm_specs(self, self.arm)

    def _reset(
        self, tensordict: TensorDictBase | None = None, set_state: bool = False, **kwargs
    ) -> TensorDictBase:
        if set_state:
            if tensordict is None or "qpos" not in tensordict:
                raise ValueError("reset(td, set_state=True) needs the entry 'qpos' in td")
            self._env.task.set_next_start(tensordict.get("qpos").detach().cpu().numpy())
        return super()._reset(tensordict, **kwargs)

    def _set_seed(self, seed: int | None) -> None:
        if seed is not None:
            self.rng = torch.Generator().manual_seed(seed)
        super()._set_seed(seed)

    def render_rgb(self, width: int = 480, height: int = 360, points=None) -> np.ndarray:
        """RGB image [height, width, 3] of the arm, the capsule and optional points [k, 3]."""
        return render_rgb(self._env.physics, self.arm, width, height, points=points)
