"""``gymnasium.make("agrl/DiffDrive-v0")``: one differential-drive robot for users outside TorchRL.

Example:
    >>> import gymnasium as gym
    >>> import agrl.envs  # registers the id
    >>> env = gym.make("agrl/DiffDrive-v0", map="dots")
    >>> observation, info = env.reset(seed=0)
    >>> observation.shape, info["achieved_goal"].shape
    ((4,), (2,))
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import torch

from agrl.envs.diffdrive import DiffDriveEnv

GYM_ID = "agrl/DiffDrive-v0"


class DiffDriveGymEnv(gym.Env):
    """A single robot of :class:`~agrl.envs.DiffDriveEnv` behind the gymnasium API.

    The reward is 0 (goals are the caller's business); ``info["achieved_goal"]`` is (x, y)
    and ``info["state"]`` the pose. Keyword arguments are those of ``DiffDriveEnv``.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(self, render_mode: str | None = None, **kwargs: Any) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        self._env = DiffDriveEnv(num_envs=1, **kwargs)
        obs_dim = self._env.observation_spec["observation"].shape[-1]
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (obs_dim,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
        self._td = None

    def _result(self) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        td = self._td.cpu()  # gymnasium's arrays are numpy, whatever ``device`` the env has
        info = {"achieved_goal": td["achieved_goal"][0].numpy(), "state": td["state"][0].numpy()}
        return td["observation"][0].numpy().copy(), info

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Resets to the start pose, or to ``options["state"]`` = (x, y, theta) when given."""
        super().reset(seed=seed)
        if seed is not None:
            self._env.set_seed(seed)
        if options and "state" in options:
            state = torch.as_tensor(options["state"], dtype=torch.float32).reshape(1, 3)
            self._td = self._env.reset(self._env.reset().set("state", state), set_state=True)
        else:
            self._td = self._env.reset()
        return self._result()

    def step(
        self, action: np.ndarray
    ) -> tuple[np.ndarray, float, bool, bool, dict[str, np.ndarray]]:
        if self._td is None:
            raise RuntimeError("call reset() before step()")
        action = torch.as_tensor(np.asarray(action, dtype=np.float32)).reshape(1, -1)
        self._td.set("action", action)
        self._td = self._env.step(self._td)["next"]
        observation, info = self._result()
        truncated = bool(self._td["truncated"][0, 0])
        return observation, 0.0, False, truncated, info

    def render(self) -> np.ndarray | None:
        return self._env.render() if self.render_mode == "rgb_array" else None


def register() -> None:
    """Registers :data:`GYM_ID` with gymnasium (idempotent)."""
    if GYM_ID not in gym.registry:
        gym.register(GYM_ID, entry_point=DiffDriveGymEnv, max_episode_steps=None)
