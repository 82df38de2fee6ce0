"""The 7-DOF arm as a dm_control task: velocity control inside the capsule.

The physics is the MJCF model of :mod:`agrl.envs.arm_model` stepped by dm_control's MuJoCo
``Physics``; the task maps actions in [-1, 1]^7 to joint-velocity commands and rejects every
step whose end state breaks the rule of :meth:`ArmModel.valid_mask` (the arm keeps the state
it had before the step).
"""

from __future__ import annotations

import collections

import mujoco
import numpy as np
from dm_control.mujoco import Physics
from dm_control.rl import control
from dm_control.suite import base
from dm_env import specs

from agrl.envs.arm_model import ASSET_PATH, NUM_JOINTS, ArmModel

CONTROL_TIMESTEP = 0.01
"""Seconds per environment step (one MuJoCo step of the model's 0.01 s timestep)."""

_INTEGRATION_STATE = mujoco.mjtState.mjSTATE_INTEGRATION


class ArmPhysics(Physics):
    """dm_control physics of the arm, with end-effector readings from the model's sensors."""

    @classmethod
    def from_asset(cls) -> ArmPhysics:
        """The physics of the package's MJCF model, at the model's default (all joints 0)."""
        return cls.from_xml_path(str(ASSET_PATH))

    def set_joint_positions(self, qpos: np.ndarray) -> None:
        """Put the arm at rest in ``qpos``, with all derived quantities recomputed."""
        with self.reset_context():
            self.data.qpos[:] = qpos

    def joint_positions(self) -> np.ndarray:
        """The 7 joint angles (rad), a copy."""
        return self.data.qpos.copy()

    def ee_pose(self, arm: ArmModel) -> tuple[np.ndarray, np.ndarray]:
        """End-effector position [3] and quaternion (w, x, y, z) [4] of the current state."""
        sensors = self.data.sensordata
        return sensors[arm.ee_pos_slice], sensors[arm.ee_quat_slice]


class CapsuleTask(base.Task):
    """Velocity-controlled arm that may only move inside the capsule.

    Args:
        arm: the model and its rule (capsule size, orientation tolerance).
        random: seed or ``numpy.random.RandomState`` (dm_control convention; the task itself
            draws nothing).

    Example:
        >>> from agrl.envs.arm_model import ArmModel
        >>> from agrl.envs.arm_task import make_arm_environment
        >>> env = make_arm_environment(ArmModel(), max_steps=5)
        >>> env.reset().observation["observation"].shape
        (7,)
    """

    def __init__(self, arm: ArmModel, random: int | np.random.RandomState | None = None) -> None:
        super().__init__(random=random)
        self.arm = arm
        self._next_start: np.ndarray | None = None
        self._state_before_step: np.ndarray | None = None

    def set_next_start(self, qpos: np.ndarray) -> None:
        """Start the next episode from ``qpos`` instead of Q0 (Go-Explore's "go" step).

        Raises:
            ValueError: if ``qpos`` is not 7 finite angles inside the joint limits.
        """
        qpos = np.asarray(qpos)
        if qpos.shape != (NUM_JOINTS,):
            raise ValueError(f"qpos must have shape ({NUM_JOINTS},), got {qpos.shape}")
        self._next_start = self.arm.check_state(qpos)

    def initialize_episode(self, physics: ArmPhysics) -> None:
        start = self.arm.q0 if self._next_start is None else self._next_start
        self._next_start = None
        self._state_before_step = None
        physics.data.qpos[:] = start
        super().initialize_episode(physics)

    def action_spec(self, physics: ArmPhysics) -> specs.BoundedArray:
        return specs.BoundedArray(
            (NUM_JOINTS,), np.float32, minimum=-1.0, maximum=1.0, name="action"
        )

    def before_step(self, action: np.ndarray, physics: ArmPhysics) -> None:
        action = np.asarray(action)
        if action.shape != (NUM_JOINTS,):
            raise ValueError(f"action must have shape ({NUM_JOINTS},), got {action.shape}")
        if not np.isfinite(action).all():
            raise ValueError(f"action contains NaN or infinite values: {action}")
        self._state_before_step = physics.get_state(sig=_INTEGRATION_STATE)
        # The actuators' ctrlrange clamps commands beyond the velocity limits.
        physics.set_control(action.astype(np.float64) * self.arm.velocity_limits)

    def after_step(self, physics: ArmPhysics) -> None:
        # base.Task.initialize_episode also calls after_step, before any step: nothing to undo.
        if self._state_before_step is not None:
            # dm_control's legacy step ends with mj_step1: the sensors describe the new state.
            pos, quat = physics.ee_pose(self.arm)
            if not self.arm.valid_mask(physics.data.qpos[None], pos[None], quat[None])[0]:
                physics.set_state(self._state_before_step, sig=_INTEGRATION_STATE)
                physics.forward()
        super().after_step(physics)

    def get_observation(self, physics: ArmPhysics) -> collections.OrderedDict:
        qpos = physics.joint_positions().astype(np.float32)
        return collections.OrderedDict(
            observation=qpos, achieved_goal=qpos.copy(), qpos=qpos.copy()
        )

    def get_reward(self, physics: ArmPhysics) -> float:
        # The goal transform of agrl.modules writes the goal-conditioned reward.
        return 0.0


def make_arm_environment(
    arm: ArmModel, *, max_steps: int = 200, random: int | None = None
) -> control.Environment:
    """The dm_control environment of the arm: ``max_steps`` steps of 0.01 s, then truncation.

    Raises:
        ValueError: if ``max_steps`` is not a positive integer.

    Example:
        >>> import numpy as np
        >>> from agrl.envs.arm_model import ArmModel
        >>> from agrl.envs.arm_task import make_arm_environment
        >>> env = make_arm_environment(ArmModel(), max_steps=2)
        >>> _ = env.reset()
        >>> env.step(np.zeros(7, np.float32)).last(), env.step(np.zeros(7, np.float32)).last()
        (False, True)
    """
    if isinstance(max_steps, bool) or not isinstance(max_steps, int) or max_steps <= 0:
        raise ValueError(f"max_steps must be a positive integer, got {max_steps!r}")
    physics = ArmPhysics.from_asset()
    # dm_control ends an episode once step_count >= time_limit / dt, a float division that
    # can land just above max_steps; half a step below the limit always ends at max_steps.
    return control.Environment(
        physics,
        CapsuleTask(arm, random=random),
        time_limit=(max_steps - 0.5) * CONTROL_TIMESTEP,
        control_timestep=CONTROL_TIMESTEP,
    )
