"""The robots of agrl as batched TorchRL environments (importable as ``agrl.envs``)."""

# The arm modules come first: they select headless rendering (MUJOCO_GL=egl, unless set)
# before dm_control loads; see agrl.envs.arm_model.
from agrl.envs.arm_env import ArmEnv
from agrl.envs.arm_model import ArmModel, ee_pose, uniform_joint_goals, valid_fraction
from agrl.envs.arm_render import save_capsule_png
from agrl.envs.batched_arm_env import BatchedArmEnv
from agrl.envs.diffdrive import DiffDriveEnv
from agrl.envs.diffdrive_kinematics import ACTION_MODES
from agrl.envs.gym_diffdrive import register as _register_gym
from agrl.envs.maps import BUILTIN_MAPS, OccupancyMap

_register_gym()

__all__ = [
    "ACTION_MODES",
    "BUILTIN_MAPS",
    "ArmEnv",
    "ArmModel",
    "BatchedArmEnv",
    "DiffDriveEnv",
    "OccupancyMap",
    "ee_pose",
    "save_capsule_png",
    "uniform_joint_goals",
    "valid_fraction",
]
