"""The robots of agrl as batched TorchRL environments (importable as ``agrl.envs``)."""

from agrl.envs.diffdrive import DiffDriveEnv
from agrl.envs.gym_diffdrive import register as _register_gym
from agrl.envs.maps import BUILTIN_MAPS, OccupancyMap

_register_gym()

__all__ = ["BUILTIN_MAPS", "DiffDriveEnv", "OccupancyMap"]
