"""The 7-DOF arm's model and rules: joint limits, the capsule, forward kinematics, goal samplers.

Everything that decides whether a joint configuration is allowed lives here, so that the
dm_control task (:mod:`agrl.envs.arm_task`), the batched env (:mod:`agrl.envs.batched_arm_env`)
and the goal-space metrics apply the same rule to the same numbers. Forward kinematics and
Jacobians come from MuJoCo itself, batched over many configurations with
:class:`mujoco.batch.Batch` (MuJoCo's own thread pool, no Python loop per configuration).
"""

from __future__ import annotations

import functools
import math
import os
from pathlib import Path

# dm_control chooses its OpenGL backend when first imported, and agrl.envs imports this module
# before dm_control: render headless (EGL) unless the user chose a backend.
os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402
from mujoco.batch import Batch  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402
from tensordict import TensorDict  # noqa: E402

ASSET_PATH = Path(__file__).parent / "assets" / "iiwa14.xml"
"""The MJCF model of the iiwa 14-like arm (package data)."""

Q0 = (1.0, math.pi / 3, 0.0, -math.pi / 3, 0.0, math.pi / 3, 0.0)
"""The start configuration of every episode (radians)."""

NUM_JOINTS = 7

_POS_STAGE = mujoco.mjtStage.mjSTAGE_POS
# Larger batches of configurations are split, so a call on a huge tensor keeps a bounded
# number of MuJoCo state rows alive.
_FK_CHUNK = 16384
# States restored through ``set_state`` often come back from float32 storage, which can round
# a configuration sitting on a joint limit to just beyond it.
_LIMIT_SLACK = 1e-5
_MAX_IDLE_ROUNDS = 5


def load_model() -> mujoco.MjModel:
    """Load a fresh copy of the arm's MuJoCo model.

    Example:
        >>> from agrl.envs.arm_model import load_model
        >>> load_model().nq
        7
    """
    return mujoco.MjModel.from_xml_path(str(ASSET_PATH))


def _positive(name: str, value: float) -> float:
    value = float(value)
    if not math.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return value


class ArmModel:
    """The arm's MuJoCo model together with the capsule rule of the manipulator experiment.

    A configuration ``q`` is valid when it is inside the joint limits, the end effector (the
    flange site ``"ee"``) lies within ``capsule_radius`` of the vertical segment that starts at
    the end-effector position of :data:`Q0` and rises ``capsule_height``, and the end-effector
    orientation is within ``orientation_tolerance`` (rotation angle) of its orientation at
    :data:`Q0`.

    Args:
        capsule_height: length of the capsule's vertical segment (m).
        capsule_radius: radius of the capsule (m).
        orientation_tolerance: largest rotation angle from the start orientation (rad).
        num_threads: threads of MuJoCo's batch thread pool for kinematics; 0 uses every core.

    Raises:
        ValueError: if a capsule parameter is not a positive finite number.

    Example:
        >>> import torch
        >>> from agrl.envs.arm_model import ArmModel
        >>> arm = ArmModel()
        >>> goals = arm.sample_valid_goals(4, torch.Generator().manual_seed(0))
        >>> bool(arm.is_valid(goals).all())
        True
    """

    def __init__(
        self,
        capsule_height: float = 0.32,
        capsule_radius: float = 0.04,
        orientation_tolerance: float = 0.25,
        *,
        num_threads: int = 0,
    ) -> None:
        self.capsule_height = _positive("capsule_height", capsule_height)
        self.capsule_radius = _positive("capsule_radius", capsule_radius)
        self.orientation_tolerance = _positive("orientation_tolerance", orientation_tolerance)
        if num_threads < 0:
            raise ValueError(f"num_threads must be >= 0, got {num_threads}")
        self.num_threads = int(num_threads)
        self.model = load_model()
        self.joint_low, self.joint_high = self.model.jnt_range.T.copy()
        self.velocity_limits = self.model.actuator_ctrlrange[:, 1].copy()
        self.q0 = np.array(Q0)
        self.ee_pos_slice = self._sensor_slice("ee_pos")
        self.ee_quat_slice = self._sensor_slice("ee_quat")
        self._ee_body = int(self.model.site("ee").bodyid[0])
        pos0, quat0 = self.ee_pose_np(self.q0[None])
        self.capsule_base = pos0[0]
        self.reference_quat = quat0[0]
        self._cos_half_tolerance = math.cos(self.orientation_tolerance / 2)
        # The 2-D projection used by plots: horizontal offset along the base-to-capsule
        # direction (the arm's reach), against the height above the capsule's base.
        self.radial_direction = self.capsule_base[:2] / np.linalg.norm(self.capsule_base[:2])

    def _sensor_slice(self, name: str) -> slice:
        sensor = self.model.sensor(name)
        return slice(int(sensor.adr[0]), int(sensor.adr[0] + sensor.dim[0]))

    # ----------------------------------------------------------------- kinematics (numpy)

    def ee_pose_np(self, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """End-effector positions [B, 3] and unit quaternions (w, x, y, z) [B, 4] of qpos [B, 7]."""
        qpos = np.asarray(qpos, dtype=np.float64).reshape(-1, NUM_JOINTS)
        pos = np.empty((len(qpos), 3))
        quat = np.empty((len(qpos), 4))
        for start in range(0, len(qpos), _FK_CHUNK):
            chunk = qpos[start : start + _FK_CHUNK]
            batch = Batch(self.model, nsim=len(chunk), nthread=self.num_threads)
            # Derived fields are copied out only if bound before the call.
            sensors = batch.bind("sensordata")
            batch.bind("qpos")[:] = chunk
            batch.forward(stage=_POS_STAGE)
            pos[start : start + len(chunk)] = sensors[:, self.ee_pos_slice]
            quat[start : start + len(chunk)] = sensors[:, self.ee_quat_slice]
        return pos, quat

    def valid_mask(self, qpos: np.ndarray, ee_pos: np.ndarray, ee_quat: np.ndarray) -> np.ndarray:
        """The rule of the environment: joint limits, capsule and orientation, per row.

        Both environments call this on MuJoCo's own sensor readings after every step, so
        they reject exactly the same steps.
        """
        in_limits = np.all((qpos >= self.joint_low) & (qpos <= self.joint_high), axis=-1)
        rel = ee_pos - self.capsule_base
        closest_z = np.clip(rel[..., 2], 0.0, self.capsule_height)
        dist_sq = rel[..., 0] ** 2 + rel[..., 1] ** 2 + (rel[..., 2] - closest_z) ** 2
        in_capsule = dist_sq <= self.capsule_radius**2
        # |<q, q_ref>| = cos(angle / 2) for unit quaternions, whatever their sign.
        cos_half = np.abs((ee_quat * self.reference_quat).sum(-1))
        return in_limits & in_capsule & (cos_half >= self._cos_half_tolerance)

    def valid_np(self, qpos: np.ndarray) -> np.ndarray:
        """Validity of each row of qpos [B, 7] (forward kinematics included)."""
        qpos = np.asarray(qpos, dtype=np.float64).reshape(-1, NUM_JOINTS)
        return self.valid_mask(qpos, *self.ee_pose_np(qpos))

    def check_state(self, qpos: np.ndarray, key: str = "qpos") -> np.ndarray:
        """Validate configurations given to ``set_state``: finite and inside the joint limits.

        Returns the configurations as float64, clipped onto the limits when they overshoot
        them by float32 rounding only.

        Raises:
            ValueError: naming ``key`` if a value is not finite or is beyond a joint limit.
        """
        qpos = np.asarray(qpos, dtype=np.float64)
        if qpos.shape[-1:] != (NUM_JOINTS,):
            raise ValueError(f"{key} must end with {NUM_JOINTS} joint angles, got {qpos.shape}")
        if not np.isfinite(qpos).all():
            raise ValueError(f"{key} contains NaN or infinite values")
        flat = qpos.reshape(-1, NUM_JOINTS)
        outside = (flat < self.joint_low - _LIMIT_SLACK) | (flat > self.joint_high + _LIMIT_SLACK)
        if outside.any():
            row, joint = np.argwhere(outside)[0]
            raise ValueError(
                f"{key} is outside the joint limits: joint {joint} of row {row} is "
                f"{flat[row, joint]:.4f} rad, limits "
                f"[{self.joint_low[joint]:.4f}, {self.joint_high[joint]:.4f}]"
            )
        return np.clip(qpos, self.joint_low, self.joint_high)

    # ---------------------------------------------------------------- public (torch)

    def ee_pose(self, q: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Forward kinematics of a batch of joint configurations.

        Args:
            q: joint angles, shape [..., 7].

        Returns:
            End-effector positions [..., 3] (m, world frame) and orientations as unit
            quaternions (w, x, y, z) [..., 4], in ``q``'s dtype and device.
        """
        q = _as_joint_tensor(q)
        pos, quat = self.ee_pose_np(q.detach().cpu().double().numpy())
        shape = q.shape[:-1]
        return (
            torch.from_numpy(pos).to(q.dtype).reshape(*shape, 3).to(q.device),
            torch.from_numpy(quat).to(q.dtype).reshape(*shape, 4).to(q.device),
        )

    def is_valid(self, q: torch.Tensor) -> torch.Tensor:
        """Which configurations of ``q`` [..., 7] obey joint limits, capsule and orientation."""
        q = _as_joint_tensor(q)
        valid = self.valid_np(q.detach().cpu().double().numpy())
        return torch.from_numpy(valid).reshape(q.shape[:-1]).to(q.device)

    def valid_fraction(self, q: torch.Tensor) -> float:
        """The fraction of the configurations in ``q`` [..., 7] that are valid."""
        valid = self.is_valid(q)
        if valid.numel() == 0:
            raise ValueError("valid_fraction needs at least one configuration, got none")
        return valid.double().mean().item()

    def height_fraction(self, q: torch.Tensor) -> torch.Tensor:
        """End-effector height above the capsule's base, divided by the capsule height."""
        pos, _ = self.ee_pose(q)
        return (pos[..., 2] - float(self.capsule_base[2])) / self.capsule_height

    def coverage_cells(self, q: torch.Tensor, num_cells: int) -> torch.Tensor:
        """Bin of each configuration [..., 7] along the capsule height, -1 if it is invalid.

        The capsule's segment is cut into ``num_cells`` equal bins of the end-effector
        height; the hemispherical caps fall into the first and last bins.
        """
        q = _as_joint_tensor(q)
        qpos = q.detach().cpu().double().numpy().reshape(-1, NUM_JOINTS)
        pos, quat = self.ee_pose_np(qpos)
        height = (pos[:, 2] - self.capsule_base[2]) / self.capsule_height
        cells = np.clip(np.floor(height * num_cells), 0, num_cells - 1).astype(np.int64)
        cells[~self.valid_mask(qpos, pos, quat)] = -1
        return torch.from_numpy(cells).reshape(q.shape[:-1]).to(q.device)

    def plot_xy(self, q: torch.Tensor) -> torch.Tensor:
        """End-effector (horizontal offset from the capsule axis, height above its base) [..., 2].

        The horizontal offset is measured along the direction from the robot's base to the
        capsule, so that the capsule projects to a stadium of width ``2 * capsule_radius``.
        """
        pos, _ = self.ee_pose(q)
        rel = pos - torch.as_tensor(self.capsule_base, dtype=pos.dtype, device=pos.device)
        radial = torch.as_tensor(self.radial_direction, dtype=pos.dtype, device=pos.device)
        return torch.stack([rel[..., :2] @ radial, rel[..., 2]], dim=-1)

    def uniform_joint_goals(self, n: int, generator: torch.Generator | None = None) -> torch.Tensor:
        """``n`` configurations [n, 7] (float32) uniform over the joint limits, capsule ignored."""
        low = torch.as_tensor(self.joint_low)
        high = torch.as_tensor(self.joint_high)
        u = _draw(torch.rand, (_count(n), NUM_JOINTS), generator)
        return (low + u * (high - low)).float()

    def sample_valid_goals(self, n: int, generator: torch.Generator | None = None) -> torch.Tensor:
        """``n`` valid configurations spread over the whole capsule [n, 7] float32.

        Each sample is an inverse-kinematics solution of an end-effector pose drawn
        uniformly in the capsule's cylinder (height uniform, position uniform on the disc)
        with an orientation drawn uniformly in the tolerance ball. The solve starts from a
        random perturbation of :data:`Q0`, which spreads the solutions along the arm's
        self-motion (elbow) manifold. Solutions that violate a joint limit, or that stop
        being valid once rounded to float32, are rejected and drawn again.

        Args:
            n: number of configurations.
            generator: source of all random numbers (same seed, same goals).

        Raises:
            RuntimeError: if several rounds in a row produce no valid sample (a capsule the
                arm cannot reach).
        """
        n = _count(n)
        found = [np.zeros((0, NUM_JOINTS), np.float32)]
        missing, idle_rounds = n, 0
        while missing:
            # A margin so that most calls finish in one round; chunks bound the memory.
            size = min(missing + missing // 4 + 8, _FK_CHUNK)
            candidates = self._ik_candidates(size, generator).astype(np.float32)
            candidates = candidates[self.valid_np(candidates)][:missing]
            idle_rounds = 0 if len(candidates) else idle_rounds + 1
            if idle_rounds == _MAX_IDLE_ROUNDS:
                raise RuntimeError(
                    f"sample_valid_goals found no valid goal in {idle_rounds} rounds of "
                    f"{size} candidates ({n - missing} of {n} found)"
                )
            found.append(candidates)
            missing -= len(candidates)
        return torch.from_numpy(np.concatenate(found))

    # ------------------------------------------------------------ inverse kinematics

    def _ik_candidates(self, m: int, generator: torch.Generator | None) -> np.ndarray:
        u = _draw(torch.rand, (m, 4), generator).numpy()
        seed_noise = _draw(torch.randn, (m, NUM_JOINTS), generator).numpy()
        axis_noise = _draw(torch.randn, (m, 3), generator).numpy()
        # Uniform on the disc and along the height; uniform in the rotation-vector ball.
        radius = self.capsule_radius * np.sqrt(u[:, 0])
        angle = 2 * math.pi * u[:, 1]
        target_pos = self.capsule_base + np.stack(
            [radius * np.cos(angle), radius * np.sin(angle), self.capsule_height * u[:, 2]], -1
        )
        axis = axis_noise / np.linalg.norm(axis_noise, axis=-1, keepdims=True)
        rotvec = axis * (self.orientation_tolerance * np.cbrt(u[:, 3]))[:, None]
        reference = Rotation.from_quat(self.reference_quat, scalar_first=True)
        target_rot = Rotation.from_rotvec(rotvec) * reference
        seeds = self.q0 + 0.5 * seed_noise
        return self._solve_ik(seeds, target_pos, target_rot)

    def _solve_ik(
        self,
        q: np.ndarray,
        target_pos: np.ndarray,
        target_rot: Rotation,
        iterations: int = 40,
        damping: float = 1e-3,
        max_step: float = 0.3,
    ) -> np.ndarray:
        """Damped least squares on the 6-D pose error, with MuJoCo's batched Jacobians."""
        q = q.copy()
        batch = Batch(self.model, nsim=len(q), nthread=self.num_threads)
        qpos, sensors = batch.bind("qpos"), batch.bind("sensordata")
        body = np.full(len(q), self._ee_body)
        eye = damping**2 * np.eye(6)
        for _ in range(iterations):
            qpos[:] = q
            batch.forward(stage=_POS_STAGE)
            pos = sensors[:, self.ee_pos_slice]
            current = Rotation.from_quat(sensors[:, self.ee_quat_slice], scalar_first=True)
            error = np.concatenate(
                [target_pos - pos, (target_rot * current.inv()).as_rotvec()], axis=-1
            )
            jacp, jacr = batch.jac(body, pos)
            jac = np.concatenate([jacp, jacr], axis=1)
            step = jac.transpose(0, 2, 1) @ np.linalg.solve(
                jac @ jac.transpose(0, 2, 1) + eye, error[..., None]
            )
            step = step[..., 0]
            norm = np.linalg.norm(step, axis=-1, keepdims=True)
            q += step * np.minimum(1.0, max_step / np.maximum(norm, 1e-12))
        return q


def _count(n: int) -> int:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
        raise ValueError(f"n must be a non-negative integer, got {n!r}")
    return int(n)


def _draw(sample, shape: tuple[int, ...], generator: torch.Generator | None) -> torch.Tensor:
    """``sample(shape)`` in float64 on the CPU, where MuJoCo and numpy use it, drawn on
    ``generator``'s device: torch refuses a CUDA generator for a CPU draw, and a stage on
    CUDA hands the env its CUDA generators."""
    device = "cpu" if generator is None else generator.device
    return sample(shape, generator=generator, dtype=torch.float64, device=device).cpu()


def _as_joint_tensor(q: torch.Tensor) -> torch.Tensor:
    q = torch.as_tensor(q)
    if q.ndim == 0 or q.shape[-1] != NUM_JOINTS:
        raise ValueError(f"joint configurations must have shape [..., 7], got {tuple(q.shape)}")
    if not q.is_floating_point():
        q = q.double()
    if not torch.isfinite(q).all():
        raise ValueError("joint configurations contain NaN or infinite values")
    return q


@functools.lru_cache(maxsize=8)
def _cached_arm(**capsule: float) -> ArmModel:
    return ArmModel(**capsule)


def ee_pose(q: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """End-effector positions [..., 3] and quaternions (w, x, y, z) [..., 4] of q [..., 7].

    Example:
        >>> import torch
        >>> from agrl.envs.arm_model import Q0, ee_pose
        >>> pos, quat = ee_pose(torch.tensor(Q0))
        >>> round(float(pos[2]), 3)
        0.244
    """
    return _cached_arm().ee_pose(q)


def sample_valid_goals(
    n: int,
    generator: torch.Generator | None = None,
    *,
    capsule_height: float = 0.32,
    capsule_radius: float = 0.04,
    orientation_tolerance: float = 0.25,
) -> torch.Tensor:
    """``n`` valid configurations spread over the capsule (see :meth:`ArmModel.sample_valid_goals`).

    Example:
        >>> import torch
        >>> from agrl.envs.arm_model import sample_valid_goals, valid_fraction
        >>> valid_fraction(sample_valid_goals(8, torch.Generator().manual_seed(0)))
        1.0
    """
    arm = _cached_arm(
        capsule_height=capsule_height,
        capsule_radius=capsule_radius,
        orientation_tolerance=orientation_tolerance,
    )
    return arm.sample_valid_goals(n, generator)


def uniform_joint_goals(n: int, generator: torch.Generator | None = None) -> torch.Tensor:
    """``n`` configurations uniform over the joint limits [n, 7] (the paper's naive goals).

    Example:
        >>> import torch
        >>> from agrl.envs.arm_model import uniform_joint_goals
        >>> uniform_joint_goals(3, torch.Generator().manual_seed(0)).shape
        torch.Size([3, 7])
    """
    return _cached_arm().uniform_joint_goals(n, generator)


def valid_fraction(
    q: torch.Tensor,
    *,
    capsule_height: float = 0.32,
    capsule_radius: float = 0.04,
    orientation_tolerance: float = 0.25,
) -> float:
    """The fraction of configurations in ``q`` [..., 7] inside limits, capsule and tolerance.

    Example:
        >>> import torch
        >>> from agrl.envs.arm_model import Q0, valid_fraction
        >>> valid_fraction(torch.tensor([Q0]))
        1.0
    """
    arm = _cached_arm(
        capsule_height=capsule_height,
        capsule_radius=capsule_radius,
        orientation_tolerance=orientation_tolerance,
    )
    return arm.valid_fraction(q)


class ArmGoalSpace:
    """The goal-space geometry protocol shared by :class:`ArmEnv` and :class:`BatchedArmEnv`.

    Exploration, goal-model feasibility metrics and evaluation use these methods without
    knowing which robot they talk to. A subclass sets ``self.arm`` (an :class:`ArmModel`) and
    ``self.rng`` (a :class:`torch.Generator`, the default source of randomness, seeded by
    ``set_seed``); goals and states come back on the env's ``device``.
    """

    arm: ArmModel
    rng: torch.Generator
    device: torch.device
    goal_dim = NUM_JOINTS
    num_coverage_cells = 32

    def _generator(self, generator: torch.Generator | None) -> torch.Generator:
        return self.rng if generator is None else generator

    def sample_valid_goals(self, n: int, generator: torch.Generator | None = None) -> torch.Tensor:
        """``n`` valid joint configurations spread over the capsule [n, 7] float32."""
        return self.arm.sample_valid_goals(n, self._generator(generator)).to(self.device)

    def is_valid_goal(self, goals: torch.Tensor) -> torch.Tensor:
        """Which goals [..., 7] obey the joint limits, the capsule and the orientation tolerance."""
        return self.arm.is_valid(goals)

    def coverage_cells(self, goals: torch.Tensor) -> torch.Tensor:
        """Bin of each goal [..., 7] along the capsule height, -1 for an invalid goal.

        The bins are :attr:`num_coverage_cells` equal slices of the end-effector height.
        """
        return self.arm.coverage_cells(goals, self.num_coverage_cells)

    def sample_uniform_states(self, n: int, generator: torch.Generator | None = None) -> TensorDict:
        """``n`` states uniform over the joint limits, ignoring the capsule (AGRL- baseline)."""
        qpos = self.arm.uniform_joint_goals(n, self._generator(generator))
        return TensorDict(
            {"qpos": qpos, "achieved_goal": qpos.clone()},
            batch_size=[len(qpos)],
            device=self.device,
        )

    def goal_plot_xy(self, goals: torch.Tensor) -> torch.Tensor:
        """End-effector position of goals [..., 7] in the plane of :meth:`plot_background`."""
        return self.arm.plot_xy(goals)

    def plot_background(self, ax) -> None:
        """Draw the capsule's outline (offset from its axis vs height) on a matplotlib axis."""
        from agrl.envs.arm_render import plot_capsule_outline

        plot_capsule_outline(ax, self.arm)
