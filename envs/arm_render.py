"""Pictures of the arm and its capsule: RGB renders, a PNG helper, a 2-D outline.

Rendering goes through dm_control's cameras, headless through EGL (``MUJOCO_GL=egl``, the
default :mod:`agrl.envs.arm_model` sets before dm_control is imported).
"""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np
import torch
from dm_control.mujoco import MovableCamera
from PIL import Image

from agrl.envs.arm_model import ArmModel
from agrl.envs.arm_task import ArmPhysics

_CAPSULE_RGBA = np.array([0.15, 0.55, 1.0, 0.35], dtype=np.float32)
_POINT_RGBA = np.array([0.85, 0.05, 0.1, 1.0], dtype=np.float32)
_POINT_RADIUS = 0.008
_SCENE_GEOMS = 1000


def _add_geom(scene: mujoco.MjvScene, kind: mujoco.mjtGeom, size, pos, rgba) -> None:
    # dm_control's scene lists only the first ngeom geoms: grow it, then fill the new one.
    scene.ngeom += 1
    mujoco.mjv_initGeom(
        scene.geoms[scene.ngeom - 1],
        kind,
        np.asarray(size, dtype=float),
        np.asarray(pos, dtype=float),
        np.eye(3).ravel(),
        rgba,
    )


def render_rgb(
    physics: ArmPhysics,
    arm: ArmModel,
    width: int = 480,
    height: int = 360,
    *,
    points: np.ndarray | torch.Tensor | None = None,
) -> np.ndarray:
    """Render the arm in ``physics``'s state with the capsule and optional 3-D points.

    The camera looks across the arm's reach, so that the arm and the whole capsule height
    are in view.

    Args:
        physics: the arm's physics (its state is what is drawn).
        arm: the capsule geometry.
        width: image width in pixels (at most 1280).
        height: image height in pixels (at most 960).
        points: world positions [k, 3] drawn as small red spheres (e.g. end effectors).

    Returns:
        The image, uint8 [height, width, 3].

    Example:
        >>> from agrl.envs.arm_model import ArmModel
        >>> from agrl.envs.arm_render import render_rgb
        >>> from agrl.envs.arm_task import ArmPhysics
        >>> arm = ArmModel()
        >>> physics = ArmPhysics.from_asset()
        >>> physics.set_joint_positions(arm.q0)
        >>> render_rgb(physics, arm, 64, 48).shape
        (48, 64, 3)
    """
    points = np.zeros((0, 3)) if points is None else np.asarray(points, dtype=float)
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"points must have shape [k, 3], got {points.shape}")
    half = arm.capsule_height / 2

    def add_capsule_and_points(_, scene: mujoco.MjvScene) -> None:
        capsule_size = [arm.capsule_radius, half, 0.0]
        capsule_centre = arm.capsule_base + [0.0, 0.0, half]
        _add_geom(scene, mujoco.mjtGeom.mjGEOM_CAPSULE, capsule_size, capsule_centre, _CAPSULE_RGBA)
        for point in points:
            _add_geom(scene, mujoco.mjtGeom.mjGEOM_SPHERE, [_POINT_RADIUS] * 3, point, _POINT_RGBA)

    camera = MovableCamera(
        physics,
        height=height,
        width=width,
        # dm_control's default scene room, plus the capsule and the points.
        max_geom=_SCENE_GEOMS + len(points) + 1,
        scene_callback=add_capsule_and_points,
    )
    reach = math.degrees(math.atan2(arm.radial_direction[1], arm.radial_direction[0]))
    lookat = [*(0.6 * arm.capsule_base[:2]), arm.capsule_base[2] + 0.15]
    camera.set_pose(lookat, distance=1.5, azimuth=reach - 90.0, elevation=-10.0)
    return camera.render()


def save_capsule_png(
    path: str | Path,
    ee_positions: np.ndarray | torch.Tensor | None = None,
    *,
    arm: ArmModel | None = None,
    qpos: np.ndarray | torch.Tensor | None = None,
    width: int = 640,
    height: int = 480,
) -> Path:
    """Write a PNG of the arm (at ``qpos``, default Q0), the capsule and end-effector points.

    This is the picture of the paper's Fig. 5/6: where a set of goals or reached states puts
    the end effector relative to the capsule.

    Args:
        path: output file.
        ee_positions: end-effector positions [k, 3] (e.g. ``ee_pose(goals)[0]``).
        arm: the model and capsule (default: the default capsule).
        qpos: the arm's configuration in the picture.
        width: image width in pixels.
        height: image height in pixels.

    Returns:
        ``path`` as a :class:`~pathlib.Path`.

    Example:
        >>> import tempfile, torch
        >>> from agrl.envs.arm_model import ee_pose, sample_valid_goals
        >>> from agrl.envs.arm_render import save_capsule_png
        >>> goals = sample_valid_goals(50, torch.Generator().manual_seed(0))
        >>> out = save_capsule_png(tempfile.mkdtemp() + "/goals.png", ee_pose(goals)[0])
        >>> out.suffix
        '.png'
    """
    arm = ArmModel() if arm is None else arm
    physics = ArmPhysics.from_asset()
    physics.set_joint_positions(arm.q0 if qpos is None else arm.check_state(np.asarray(qpos)))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    image = render_rgb(physics, arm, width, height, points=ee_positions)
    Image.fromarray(image).save(path)
    return path


def plot_capsule_outline(ax, arm: ArmModel) -> None:
    """Draw the capsule's side view on a matplotlib axis, in :meth:`ArmModel.plot_xy` units.

    The horizontal axis is the end effector's offset from the capsule axis along the arm's
    reach, the vertical axis its height above the start; the capsule is a stadium there.
    """
    r, h = arm.capsule_radius, arm.capsule_height
    top = np.linspace(0.0, math.pi, 50)
    bottom = np.linspace(math.pi, 2 * math.pi, 50)
    xs = np.concatenate([r * np.cos(top), r * np.cos(bottom), [r]])
    zs = np.concatenate([h + r * np.sin(top), r * np.sin(bottom), [h]])
    ax.plot(xs, zs, color="tab:blue", linewidth=1.5, label="capsule")
    ax.plot([0.0], [0.0], marker="x", color="black", linestyle="none", label="start")
    ax.set_aspect("equal")
    ax.set_xlabel("offset from the capsule axis along the reach [m]")
    ax.set_ylabel("height above the start [m]")
