"""N arms in the capsule at once: one TorchRL env over MuJoCo's batched simulation."""

from __future__ import annotations

import mujoco
import numpy as np
import torch
from mujoco.batch import Batch
from tensordict import TensorDict, TensorDictBase
from torchrl.envs import EnvBase

from agrl.envs.arm_env import set_arm_specs
from agrl.envs.arm_model import NUM_JOINTS, ArmGoalSpace, ArmModel
from agrl.envs.arm_render import render_rgb
from agrl.envs.arm_task import ArmPhysics

# Stepping to the velocity stage leaves the sensors at the new state, as dm_control's legacy
# step (mj_step2 then mj_step1) does, so both envs check the same readings.
_VEL_STAGE = mujoco.mjtStage.mjSTAGE_VEL
_NO_STAGE = mujoco.mjtStage.mjSTAGE_NONE


def _positive_int(name: str, value: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value <= 0:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


class BatchedArmEnv(ArmGoalSpace, EnvBase):
    """``num_envs`` 7-DOF arms in the capsule, stepped together by MuJoCo's thread pool.

    Same model, same rules and same trajectories as :class:`~agrl.envs.ArmEnv` (bit for bit,
    for the same actions): each step applies the action (in [-1, 1]^7, scaled to the joint
    velocity limits) as a velocity command for 0.01 s, and every arm whose step would leave
    the capsule, exceed the orientation tolerance or cross a joint limit keeps its previous
    state. The N MuJoCo states live in one :class:`mujoco.batch.Batch`, so a step is one call
    into MuJoCo's C++ thread pool rather than a Python loop over the arms.

    ``reset(td, set_state=True)`` restores each arm (those of ``td["_reset"]`` when given)
    to ``td["qpos"]`` at rest; arms are truncated after ``max_steps`` steps.

    Args:
        num_envs: number of arms (the env's ``batch_size`` is ``[num_envs]``).
        device: device of the output tensors (MuJoCo runs on the CPU).
        max_steps: episode length.
        capsule_height: length of the capsule's vertical segment (m).
        capsule_radius: capsule radius (m).
        orientation_tolerance: largest end-effector rotation from the start (rad).
        num_threads: MuJoCo threads; 0 uses every core.

    Raises:
        ValueError: for a non-positive ``num_envs``, ``max_steps`` or capsule parameter.

    Example:
        >>> import torch
        >>> from agrl.envs import BatchedArmEnv
        >>> env = BatchedArmEnv(num_envs=8, max_steps=50)
        >>> td = env.rollout(50)
        >>> td["next", "observation"].shape
        torch.Size([8, 50, 7])
        >>> bool(env.is_valid_goal(td["next", "achieved_goal"]).all())
        True
    """

    _supports_set_state = True
    batch_locked = True

    def __init__(
        self,
        num_envs: int = 1,
        *,
        device: torch.device | str = "cpu",
        max_steps: int = 200,
        capsule_height: float = 0.32,
        capsule_radius: float = 0.04,
        orientation_tolerance: float = 0.25,
        num_threads: int = 0,
    ) -> None:
        num_envs = _positive_int("num_envs", num_envs)
        self.max_steps = _positive_int("max_steps", max_steps)
        super().__init__(device=device, batch_size=torch.Size([num_envs]))
        self.num_envs = num_envs
        self.arm = ArmModel(
            capsule_height, capsule_radius, orientation_tolerance, num_threads=num_threads
        )
        self.rng = torch.Generator()
        self._sim = Batch(self.arm.model, nsim=num_envs, nthread=num_threads, persistent=True)
        # Derived fields are copied out after a call only if bound beforehand.
        self._qpos = self._sim.bind("qpos")
        self._ctrl = self._sim.bind("ctrl")
        self._sensors = self._sim.bind("sensordata")
        self._steps = np.zeros(num_envs, dtype=np.int64)
        self._render_physics: ArmPhysics | None = None
        set_arm_specs(self, self.arm)
        self._restart(np.arange(num_envs), self.arm.q0)

    def _restart(self, ids: np.ndarray, qpos: np.ndarray) -> None:
        # As dm_control's reset: default data, then the start pose at rest, then forward.
        self._sim.reset(ids=ids, stage=_NO_STAGE)
        self._qpos[ids] = qpos
        self._sim.forward(ids=ids, stage=_VEL_STAGE)
        self._steps[ids] = 0

    def _observation(self) -> dict[str, torch.Tensor]:
        qpos = torch.from_numpy(self._qpos.astype(np.float32))
        return {"observation": qpos, "achieved_goal": qpos.clone(), "qpos": qpos.clone()}

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get("action")
        if action.shape != (self.num_envs, NUM_JOINTS):
            raise ValueError(
                f"action must have shape ({self.num_envs}, {NUM_JOINTS}), got {tuple(action.shape)}"
            )
        command = action.detach().cpu().double().numpy()
        if not np.isfinite(command).all():
            raise ValueError("action contains NaN or infinite values")
        before = self._sim.state.copy()
        # The actuators' ctrlrange clamps commands beyond the velocity limits.
        self._ctrl[:] = command * self.arm.velocity_limits
        self._sim.step(stage=_VEL_STAGE)
        sensors = self._sensors
        valid = self.arm.valid_mask(
            self._qpos, sensors[:, self.arm.ee_pos_slice], sensors[:, self.arm.ee_quat_slice]
        )
        if not valid.all():
            # A written state row is what the simulation starts its next call from.
            rejected = ~valid
            self._sim.state[rejected] = before[rejected]
        self._steps += 1
        truncated = torch.from_numpy(self._steps >= self.max_steps).unsqueeze(-1)
        out = {
            **self._observation(),
            "reward": torch.zeros(self.num_envs, 1),
            "done": truncated,
            "terminated": torch.zeros_like(truncated),
            "truncated": truncated.clone(),
        }
        return TensorDict(out, batch_size=self.batch_size, device=self.device)

    def _reset(
        self, tensordict: TensorDictBase | None = None, set_state: bool = False, **kwargs
    ) -> TensorDictBase:
        if tensordict is not None and "_reset" in tensordict:
            mask = tensordict.get("_reset").reshape(self.num_envs, -1).any(-1)
            ids = np.flatnonzero(mask.cpu().numpy())
        else:
            ids = np.arange(self.num_envs)
        if set_state:
            if tensordict is None or "qpos" not in tensordict:
                raise ValueError("reset(td, set_state=True) needs the entry 'qpos' in td")
            qpos = tensordict.get("qpos")
            if qpos.shape != (self.num_envs, NUM_JOINTS):
                raise ValueError(
                    f"qpos must have shape ({self.num_envs}, {NUM_JOINTS}), got {tuple(qpos.shape)}"
                )
            start = self.arm.check_state(qpos.detach().cpu().numpy()[ids])
        else:
            start = self.arm.q0
        if len(ids):
            self._restart(ids, start)
        flag = torch.zeros(self.num_envs, 1, dtype=torch.bool)
        out = {
            **self._observation(),
            "done": flag,
            "terminated": flag.clone(),
            "truncated": flag.clone(),
        }
        return TensorDict(out, batch_size=self.batch_size, device=self.device)

    def _set_seed(self, seed: int | None) -> None:
        if seed is not None:
            self.rng = torch.Generator().manual_seed(seed)

    def render_rgb(
        self, index: int = 0, width: int = 480, height: int = 360, points=None
    ) -> np.ndarray:
        """RGB image [height, width, 3] of arm ``index``, the capsule and optional points [k, 3]."""
        if not 0 <= index < self.num_envs:
            raise ValueError(f"index must be in [0, {self.num_envs}), got {index}")
        if self._render_physics is None:
            self._render_physics = ArmPhysics.from_asset()
        self._render_physics.set_joint_positions(self._qpos[index])
        return render_rgb(self._render_physics, self.arm, width, height, points=points)
