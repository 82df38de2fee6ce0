"""Batched fastsim-like kinematics of a differential-drive disk robot, as bare tensor ops.

This is the physics of :class:`~agrl.envs.DiffDriveEnv`, kept free of TorchRL and
TensorDict so that the env and the throughput benchmark's bare-torch limit run the very same
arithmetic.

Per move (Euler, wheel radius 1, wheel commands ``v_l, v_r`` in units per move):
``theta += (v_r - v_l) / (2 * wheel_separation)``, then
``x += 0.5 (v_l + v_r) cos(theta)``, ``y += 0.5 (v_l + v_r) sin(theta)``.
A move whose end point lies in a blocked cell of the clearance grid is undone: the whole pose
is kept, as in fastsim's default "sticky walls" (the paper's simulator), or, with
``sticky_walls=False`` (fastsim's other mode, not in the paper), the position is kept and the
turn is made, so a robot pressed against an obstacle can turn away while it pushes.
One env step repeats the same command ``substeps`` times.

Two action modes (:data:`ACTION_MODES`) map an action in ``[-1, 1]^2`` to wheel commands:

- ``wheels``: the action is ``(v_l, v_r)`` itself; a step turns at most
  ``substeps * speed / wheel_separation`` (0.25 rad with the defaults);
- ``dv``: the original experiments' controller: the action ``(turn, speed)`` becomes
  ``(v_l, v_r) = (pi turn + speed, -pi turn + speed)``, so a step turns up to
  ``substeps * pi * speed / wheel_separation`` (0.79 rad) on the spot and travels up to
  ``substeps * speed`` (5 units), as in ``wheels``. A positive turn lowers the heading.

Example:
    >>> import torch
    >>> from agrl.envs.maps import OccupancyMap
    >>> from agrl.envs.diffdrive_kinematics import DiffDriveKinematics
    >>> grid = OccupancyMap.from_spec("dots", robot_radius=10.0)
    >>> kinematics = DiffDriveKinematics(torch.from_numpy(grid.blocked.copy()))
    >>> pose = torch.tensor([[500.0, 500.0, 0.0]])
    >>> kinematics.step(pose, torch.tensor([[1.0, 1.0]]))
    tensor([[505., 500.,   0.]])
    >>> dv = DiffDriveKinematics(torch.from_numpy(grid.blocked.copy()), action="dv")
    >>> dv.step(pose, torch.tensor([[1.0, 0.0]]))  # a full turn on the spot: -pi / 4
    tensor([[500.0000, 500.0000,  -0.7854]])
"""

from __future__ import annotations

import math

import torch

ACTION_MODES = ("wheels", "dv")


class DiffDriveKinematics:
    """Steps N robot poses ``[N, 3] = (x, y, theta)`` at once.

    Args:
        blocked: ``[H, W]`` bool clearance grid (True = a centre in this unit cell collides).
            Every cell within one move of the grid's border must be blocked, so end points
            always index inside the grid (:func:`agrl.envs.maps.blocked_cells` ensures it).
        wheel_separation: distance between the wheels.
        max_wheel_speed: wheel travel per move for a command of 1.
        substeps: moves per env step.
        action: how an action becomes wheel commands: ``wheels`` or ``dv`` (see the module).
        sticky_walls: a blocked move keeps the heading too (True, fastsim's default) or
            makes its turn (False).
    """

    def __init__(
        self,
        blocked: torch.Tensor,
        wheel_separation: float = 20.0,
        max_wheel_speed: float = 1.0,
        substeps: int = 5,
        action: str = "wheels",
        sticky_walls: bool = True,
    ) -> None:
        if action not in ACTION_MODES:
            raise ValueError(f"action must be one of {ACTION_MODES}, got {action!r}")
        if blocked.dtype != torch.bool or blocked.ndim != 2:
            raise ValueError(
                f"blocked must be a 2-D bool grid, got {blocked.dtype} {blocked.shape}"
            )
        if substeps < 1:
            raise ValueError(f"substeps must be >= 1, got {substeps}")
        if not 0 < max_wheel_speed <= 5:
            # Larger moves could jump over thin obstacles and leave the padded grid.
            raise ValueError(f"max_wheel_speed must be in (0, 5], got {max_wheel_speed}")
        if wheel_separation <= 0:
            raise ValueError(f"wheel_separation must be positive, got {wheel_separation}")
        self.width = blocked.shape[1]
        self.free_flat = (~blocked).flatten().contiguous()
        self.speed = float(max_wheel_speed)
        self.turn_scale = float(max_wheel_speed) / (2.0 * wheel_separation)
        self.substeps = int(substeps)
        self.action = action
        self.sticky_walls = bool(sticky_walls)

    def to(self, device: torch.device | str) -> DiffDriveKinematics:
        """Moves the grid to ``device`` (in place) and returns self."""
        self.free_flat = self.free_flat.to(device)
        return self

    def step(self, pose: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """One env step: ``substeps`` moves with the wheel commands of ``action``.

        Args:
            pose: ``[N, 3]`` float poses, all collision-free.
            action: ``[N, 2]`` actions in ``[-1, 1]`` (clipped): (left, right) wheel commands,
                or (turn, speed) in ``dv`` mode.

        Returns:
            The new ``[N, 3]`` poses (a transposed view of a ``[3, N]`` tensor), heading
            wrapped to ``[-pi, pi)``.
        """
        first, second = action.clamp(-1.0, 1.0).unbind(-1)
        if self.action == "dv":  # v_r - v_l = -2 pi turn, (v_l + v_r) / 2 = speed
            forward = second * self.speed
            turn = first * (-2.0 * math.pi * self.turn_scale)
        else:
            forward = (first + second) * (0.5 * self.speed)
            turn = (second - first) * self.turn_scale
        x, y, theta = pose.unbind(-1)
        for _ in range(self.substeps):
            new_theta = theta + turn
            new_x = torch.addcmul(x, forward, new_theta.cos())
            new_y = torch.addcmul(y, forward, new_theta.sin())
            free = self.free_flat[new_y.long() * self.width + new_x.long()]
            x = torch.where(free, new_x, x)
            y = torch.where(free, new_y, y)
            theta = torch.where(free, new_theta, theta) if self.sticky_walls else new_theta
        theta = torch.remainder(theta + math.pi, 2 * math.pi) - math.pi
        # Stacked along dim 0 and viewed as [N, 3]: the column-major layout keeps each
        # coordinate contiguous, which makes this stack and the next step's unbind cheap.
        return torch.stack((x, y, theta)).T
