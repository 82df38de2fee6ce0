"""The differential-drive robot in a 2-D map with obstacles, as a batched TorchRL env.

Example:
    >>> import torch
    >>> from agrl.envs import DiffDriveEnv
    >>> env = DiffDriveEnv(num_envs=64, map="dots")
    >>> td = env.rollout(10, break_when_any_done=False)
    >>> td["next", "achieved_goal"].shape
    torch.Size([64, 10, 2])
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from agrl.envs.diffdrive_kinematics import DiffDriveKinematics
from agrl.envs.maps import WORLD_SIZE, OccupancyMap
from agrl.envs.range_sensors import RangeSensors

COVERAGE_BIN = 10  # units per side of the coverage bins over the reachable space


def pose_observation(state: torch.Tensor) -> torch.Tensor:
    """The paper's observation ``[x/600, y/600, cos theta, sin theta]`` of ``[N, 3]`` poses."""
    x, y, theta = state.unbind(-1)
    scale = 1.0 / WORLD_SIZE
    # Stacked along dim 0 then viewed as [N, 4]: much cheaper than a cat of thin columns.
    return torch.stack((x * scale, y * scale, theta.cos(), theta.sin())).T


class DiffDriveEnv(EnvBase):
    """N differential-drive disk robots stepped at once, fastsim-like (paper section V).

    The env is stateless: the pose ``"state"`` ``(x, y, theta)`` and ``"step_count"`` travel in
    the tensordict, so ``reset(td, set_state=True)`` puts each robot in the state given in
    ``td`` (Go-Explore's "go" step) and partial resets follow the ``"_reset"`` mask.

    Keys: ``"observation"`` ``[x/600, y/600, cos theta, sin theta]`` (+ ``lasers`` range
    readings / ``laser_range``), ``"achieved_goal"`` ``(x, y)``, ``"action"`` in ``[-1, 1]^2``
    (``action="wheels"``: the (left, right) wheel commands; ``"dv"``: (turn, speed), the
    original experiments' controller, see :mod:`agrl.envs.diffdrive_kinematics`),
    ``"reward"`` 0 (a goal transform writes the task's reward).
    Episodes are truncated (never terminated) after ``max_steps`` steps.

    Args:
        num_envs: number of robots N (the batch size).
        map: built-in map name (``dots``, ``maze``, ``alley_right``) or an image file
            (black = obstacle; square images are scaled to 600 x 600).
        start: start pose ``(x, y, theta)``; defaults to the map's (see
            :class:`~agrl.envs.maps.OccupancyMap`).
        max_steps: episode length (truncation).
        substeps: kinematic moves per step (each undone on collision, see ``sticky_walls``).
        robot_radius: radius of the robot's disk.
        wheel_separation: distance between the wheels.
        max_wheel_speed: wheel travel per move at a command of 1.
        lasers: number of range sensors appended to the observation (0 = none, the paper's).
        laser_fov: angular spread of the lasers, in degrees, centred on the heading.
        laser_range: maximal laser reading, in units.
        action: ``"wheels"`` (raw wheel commands; a step turns at most 0.25 rad) or ``"dv"``
            ((turn, speed); a step turns up to 0.79 rad on the spot).
        sticky_walls: a move undone on collision keeps the heading as well (True, fastsim's
            default and the paper's) or still makes its turn (False, not in the paper).
        device: where the tensors live.
        seed: seed of the env's generator (random actions).
    """

    _supports_set_state = True
    goal_dim = 2
    #: the entry holding ``(x, y, theta)``: goals relative to the robot are taken in its frame
    heading_pose_key = "state"

    def __init__(
        self,
        num_envs: int = 1,
        *,
        map: str | Path = "dots",  # noqa: A002 - the user-facing name of the option
        start: tuple[float, float, float] | None = None,
        max_steps: int = 200,
        substeps: int = 5,
        robot_radius: float = 10.0,
        wheel_separation: float = 20.0,
        max_wheel_speed: float = 1.0,
        lasers: int = 0,
        laser_fov: float = 180.0,
        laser_range: float = 100.0,
        action: str = "wheels",
        sticky_walls: bool = True,
        device: torch.device | str = "cpu",
        seed: int | None = None,
    ) -> None:
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        if max_steps < 1:
            raise ValueError(f"max_steps must be >= 1, got {max_steps}")
        if lasers < 0:
            raise ValueError(f"lasers must be >= 0, got {lasers}")
        super().__init__(batch_size=torch.Size([num_envs]), device=device)
        self.grid = OccupancyMap.from_spec(
            map, robot_radius, tuple(start) if start is not None else None
        )
        self.max_steps = int(max_steps)
        self.kinematics = DiffDriveKinematics(
            torch.from_numpy(self.grid.blocked.copy()),
            wheel_separation=wheel_separation,
            max_wheel_speed=max_wheel_speed,
            substeps=substeps,
            action=action,
            sticky_walls=sticky_walls,
        ).to(self.device)
        self.lasers = (
            RangeSensors(
                torch.from_numpy(self.grid.obstacles.copy()), lasers, laser_fov, laser_range
            ).to(self.device)
            if lasers
            else None
        )
        self._start = torch.tensor(self.grid.start, dtype=torch.float32, device=self.device)
        self._reachable_cells = torch.from_numpy(np.flatnonzero(self.grid.reachable.ravel())).to(
            self.device
        )
        self._reachable_flat = torch.from_numpy(self.grid.reachable.ravel().copy()).to(self.device)
        self._coverage_index = self._make_coverage_index()
        self._generator = torch.Generator(device=self.device)
        self._generator.manual_seed(
            seed if seed is not None else int(torch.empty((), dtype=torch.int64).random_())
        )
        self._last_state = self._start.expand(num_envs, 3).clone()
        self._start_pool: torch.Tensor | None = None
        self._pinned = 0
        self._make_specs(num_envs)

    @property
    def action_mode(self) -> str:
        """How actions become wheel commands: ``"wheels"`` or ``"dv"``."""
        return self.kinematics.action

    # ------------------------------------------------------------------ specs
    def _make_specs(self, n: int) -> None:
        obs_dim = 4 + (self.lasers.count if self.lasers else 0)
        size = float(WORLD_SIZE)
        state = Unbounded(shape=(n, 3), dtype=torch.float32, device=self.device)
        step_count = Bounded(0, self.max_steps, shape=(n, 1), dtype=torch.int64, device=self.device)
        self.observation_spec = Composite(
            observation=Unbounded(shape=(n, obs_dim), dtype=torch.float32, device=self.device),
            achieved_goal=Bounded(0.0, size, shape=(n, 2), dtype=torch.float32, device=self.device),
            state=state,
            step_count=step_count,
            shape=(n,),
            device=self.device,
        )
        self.state_spec = Composite(
            state=state.clone(), step_count=step_count.clone(), shape=(n,), device=self.device
        )
        self.action_spec = Bounded(-1.0, 1.0, shape=(n, 2), dtype=torch.float32, device=self.device)
        self._action_shape = self.action_spec.shape
        self.reward_spec = Unbounded(shape=(n, 1), dtype=torch.float32, device=self.device)
        flag = Categorical(2, shape=(n, 1), dtype=torch.bool, device=self.device)
        self.done_spec = Composite(
            done=flag.clone(),
            terminated=flag.clone(),
            truncated=flag.clone(),
            shape=(n,),
            device=self.device,
        )

    # ------------------------------------------------------------- dynamics
    def _observe(self, state: torch.Tensor, step_count: torch.Tensor, **flags: Any) -> TensorDict:
        observation = pose_observation(state)
        if self.lasers is not None:
            readings = self.lasers(state) * (1.0 / self.lasers.max_range)
            observation = torch.cat((observation, readings), dim=-1)
        self._last_state = state
        # Every entry is built here with the right batch size and device, so skip the
        # validating constructor on this hot path (as TorchRL's own brax env does).
        return TensorDict._new_unsafe(
            {
                "observation": observation,
                "achieved_goal": state[:, :2],
                "state": state,
                "step_count": step_count,
                **flags,
            },
            batch_size=self.batch_size,
            device=self.device,
        )

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get("action")
        if action.shape != self._action_shape:
            raise ValueError(
                f"action must have shape {tuple(self._action_shape)}, got {tuple(action.shape)}"
            )
        # One reduction instead of an elementwise test: NaN and inf both poison the sum.
        if not math.isfinite(float(action.sum())):
            raise ValueError("action contains NaN or infinite values")
        state = self.kinematics.step(tensordict.get("state"), action)
        step_count = tensordict.get("step_count") + 1
        truncated = step_count >= self.max_steps
        return self._observe(
            state,
            step_count,
            reward=torch.zeros(step_count.shape, dtype=torch.float32, device=self.device),
            done=truncated,
            terminated=torch.zeros_like(truncated),
            truncated=truncated,
        )

    def _reset(self, tensordict: TensorDictBase | None, **kwargs: Any) -> TensorDictBase:
        n = self.batch_size[0]
        if kwargs.get("set_state"):
            if tensordict is None or "state" not in tensordict:
                raise ValueError('reset(td, set_state=True) needs the robot poses under "state"')
            state = self._checked_state(tensordict.get("state"))
        elif self._start_pool is not None:
            pick = torch.randint(
                len(self._start_pool), (n,), generator=self._generator, device=self.device
            )
            state = self._start_pool[pick]
            state[: self._pinned] = self._start
        else:
            state = self._start.expand(n, 3).clone()
        reset_mask = tensordict.get("_reset", None) if tensordict is not None else None
        if reset_mask is not None and "state" in tensordict:
            # Robots outside the mask keep their pose (TorchRL merges the rest of the entries).
            state = torch.where(reset_mask.view(n, 1), state, tensordict.get("state"))
        zeros = torch.zeros((n, 1), dtype=torch.bool, device=self.device)
        return self._observe(
            state,
            torch.zeros((n, 1), dtype=torch.int64, device=self.device),
            done=zeros,
            terminated=zeros.clone(),
            truncated=zeros.clone(),
        )

    def set_start_states(self, states: torch.Tensor | None, pinned: int = 0) -> None:
        """Resets (without ``set_state``) draw each robot's pose uniformly from ``states``
        ``[M, 3]`` instead of the start pose; ``None`` restores the start pose.

        Training can so begin episodes all over the map, e.g. from a Go-Explore archive,
        while the first ``pinned`` robots still start every episode from the start pose.
        """
        if not 0 <= pinned <= self.batch_size[0]:
            raise ValueError(f"pinned must be in [0, {self.batch_size[0]}], got {pinned}")
        self._pinned = int(pinned)
        if states is not None:
            states = states.to(device=self.device, dtype=torch.float32).reshape(-1, 3)
            if len(states) == 0:
                raise ValueError("set_start_states needs at least one state")
            valid = self.is_valid_state(states)
            if not valid.all():
                bad = int((~valid).nonzero()[0, 0])
                raise ValueError(f"start state {bad} = {states[bad].tolist()} is not free")
        self._start_pool = states

    def is_valid_state(self, states: torch.Tensor) -> torch.Tensor:
        """Whether each pose ``[..., 3]`` is finite and collision-free (a pose the robot can
        be set to), ``[...]``."""
        states = states.to(device=self.device, dtype=torch.float32)
        return torch.isfinite(states).all(-1) & self._free_at(states[..., :2])

    def _checked_state(self, state: torch.Tensor) -> torch.Tensor:
        """Validates poses given to ``set_state``: shape, finite, collision-free."""
        expected = (self.batch_size[0], 3)
        if tuple(state.shape) != expected:
            raise ValueError(f'"state" must have shape {expected}, got {tuple(state.shape)}')
        state = state.to(device=self.device, dtype=torch.float32)
        free = self.is_valid_state(state)
        if not free.all():
            bad = int((~free).nonzero()[0, 0])
            raise ValueError(
                f'"state"[{bad}] = {state[bad].tolist()} is not finite or puts the robot '
                "inside an obstacle (or outside the map)"
            )
        return state.clone()

    def _set_seed(self, seed: int | None) -> None:
        if seed is None:
            seed = int(torch.empty((), dtype=torch.int64).random_())
        self._generator.manual_seed(seed)

    def get_extra_state(self) -> dict[str, torch.Tensor]:
        """The generator's state, so that ``env.state_dict()`` makes runs resumable."""
        return {"generator": self._generator.get_state()}

    def set_extra_state(self, state: dict[str, torch.Tensor]) -> None:
        self._generator.set_state(state["generator"])

    def rand_action(self, tensordict: TensorDictBase | None = None) -> TensorDictBase:
        """Uniform random actions in ``[-1, 1]^2``, drawn from the env's own (seeded)
        generator."""
        action = (
            torch.rand(self.action_spec.shape, generator=self._generator, device=self.device)
            .mul_(2)
            .sub_(1)
        )
        if tensordict is None:
            return TensorDict({"action": action}, batch_size=self.batch_size, device=self.device)
        tensordict.set("action", action)
        return tensordict

    # --------------------------------------------------- goal-space geometry
    def _cells(self, xy: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Flat unit-cell index of each position and whether it lies inside the map."""
        inside = ((xy >= 0) & (xy < WORLD_SIZE)).all(-1) & torch.isfinite(xy).all(-1)
        cells = xy.clamp(0, WORLD_SIZE - 1).nan_to_num(0).long()
        return cells[..., 1] * WORLD_SIZE + cells[..., 0], inside

    def _free_at(self, xy: torch.Tensor) -> torch.Tensor:
        flat, inside = self._cells(xy)
        return inside & self.kinematics.free_flat[flat]

    def is_valid_goal(self, goals: torch.Tensor) -> torch.Tensor:
        """Whether each ``(x, y)`` is collision-free and reachable from the start ``[...]``."""
        goals = goals.to(self.device)
        flat, inside = self._cells(goals)
        return inside & self._reachable_flat[flat]

    def _draw_device(self, generator: torch.Generator | None) -> torch.device:
        """Where a draw from ``generator`` happens: on its own device (torch refuses a CPU
        generator for a CUDA draw), so that a CPU generator gives the same numbers whichever
        device the env lives on; on the env's device without one."""
        return self.device if generator is None else generator.device

    def sample_valid_goals(self, n: int, generator: torch.Generator | None = None) -> torch.Tensor:
        """``n`` positions uniform over the reachable collision-free space, ``[n, 2]``, on the
        env's device (drawn on ``generator``'s)."""
        draw_on = self._draw_device(generator)
        pick = torch.randint(len(self._reachable_cells), (n,), generator=generator, device=draw_on)
        cells = self._reachable_cells[pick.to(self.device)]
        corner = torch.stack((cells % WORLD_SIZE, cells // WORLD_SIZE), dim=-1).float()
        offset = torch.rand((n, 2), generator=generator, device=draw_on)
        return corner + offset.to(self.device)

    def _make_coverage_index(self) -> torch.Tensor:
        """Map from coarse bin to its index among the bins holding reachable space (or -1)."""
        bins = WORLD_SIZE // COVERAGE_BIN
        reachable = self.grid.reachable.reshape(bins, COVERAGE_BIN, bins, COVERAGE_BIN)
        occupied = torch.from_numpy(reachable.any(axis=(1, 3)).ravel().copy())
        index = torch.full(occupied.shape, -1, dtype=torch.long)
        index[occupied] = torch.arange(int(occupied.sum()))
        return index.to(self.device)

    @property
    def coverage_cell_weights(self) -> torch.Tensor:
        """Share of the reachable free space in each coverage bin ``[num_coverage_cells]``."""
        bins = WORLD_SIZE // COVERAGE_BIN
        area = self.grid.reachable.reshape(bins, COVERAGE_BIN, bins, COVERAGE_BIN).sum((1, 3))
        area = torch.from_numpy(area.ravel()).to(self.device)[self._coverage_index >= 0]
        return area.float() / area.sum()

    @property
    def num_coverage_cells(self) -> int:
        """Number of 10 x 10 bins that hold reachable space (the coverage denominator)."""
        return int((self._coverage_index >= 0).sum())

    def coverage_cells(self, goals: torch.Tensor) -> torch.Tensor:
        """Coverage-bin index of each valid goal, -1 for invalid ones, ``[...]``."""
        goals = goals.to(self.device)
        bins = (goals.clamp(0, WORLD_SIZE - 1).nan_to_num(0) // COVERAGE_BIN).long()
        index = self._coverage_index[bins[..., 1] * (WORLD_SIZE // COVERAGE_BIN) + bins[..., 0]]
        return torch.where(self.is_valid_goal(goals), index, torch.full_like(index, -1))

    def sample_uniform_states(self, n: int, generator: torch.Generator | None = None) -> TensorDict:
        """States uniform over the map's box, ignoring obstacles (the paper's AGRL- baseline),
        on the env's device (drawn on ``generator``'s)."""
        box = torch.tensor([WORLD_SIZE, WORLD_SIZE, 2 * math.pi], device=self.device)
        offset = torch.tensor([0.0, 0.0, -math.pi], device=self.device)
        unit = torch.rand((n, 3), generator=generator, device=self._draw_device(generator))
        state = unit.to(self.device) * box + offset
        return TensorDict(
            {
                "state": state,
                "step_count": torch.zeros((n, 1), dtype=torch.int64, device=self.device),
                "achieved_goal": state[:, :2].clone(),
            },
            batch_size=[n],
            device=self.device,
        )

    # -------------------------------------------------------------- drawing
    def plot_background(self, ax: Any) -> None:
        """Draws the map (obstacles black, unreachable free space grey) on a matplotlib axis."""
        from agrl.envs.diffdrive_render import map_image

        ax.imshow(map_image(self.grid), extent=(0, WORLD_SIZE, WORLD_SIZE, 0))
        ax.set_xlim(0, WORLD_SIZE)
        ax.set_ylim(WORLD_SIZE, 0)
        ax.set_aspect("equal")

    def goal_plot_xy(self, goals: torch.Tensor) -> torch.Tensor:
        """Goals drawn as they are: ``(x, y)`` on the map."""
        return goals

    def render(self, goals: torch.Tensor | None = None) -> np.ndarray:
        """RGB ``[600, 600, 3]`` uint8 image of the map, the robots' last poses and ``goals``."""
        from agrl.envs.diffdrive_render import render_robots

        return render_robots(self.grid, self._last_state, goals, self.grid.robot_radius)
