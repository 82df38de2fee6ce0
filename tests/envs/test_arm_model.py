"""The arm's model and rules: kinematics, validity, goal samplers, pictures."""

import math
import os

# dm_control picks its OpenGL backend on first import; render headless (as `make test` does).
os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
import torch  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from PIL import Image  # noqa: E402

from agrl.envs.arm_model import (  # noqa: E402
    Q0,
    ArmModel,
    ee_pose,
    load_model,
    sample_valid_goals,
    uniform_joint_goals,
    valid_fraction,
)
from agrl.envs.arm_render import render_rgb, save_capsule_png  # noqa: E402
from agrl.envs.arm_task import ArmPhysics  # noqa: E402
from agrl.envs.batched_arm_env import BatchedArmEnv  # noqa: E402


@pytest.fixture(scope="module")
def arm():
    return ArmModel()


def test_model_matches_the_iiwa14_facts():
    model = load_model()
    assert (model.nq, model.nu) == (7, 7)
    np.testing.assert_allclose(
        np.degrees(model.jnt_range[:, 1]), [170, 120, 170, 120, 170, 120, 175]
    )
    np.testing.assert_allclose(
        model.actuator_ctrlrange[:, 1], [1.48, 1.48, 1.75, 1.31, 2.27, 2.36, 2.36]
    )
    assert model.opt.timestep == pytest.approx(0.01)
    # Straight up, the flange is 0.36 + 0.42 + 0.40 + 0.126 m above the base.
    pos, _ = ee_pose(torch.zeros(7, dtype=torch.float64))
    np.testing.assert_allclose(pos.numpy(), [0, 0, 1.306], atol=1e-12)


def test_start_pose_is_the_bottom_of_the_capsule_pointing_down(arm):
    # The original experiment's capsule spans z = 0.244 m to 0.564 m.
    assert arm.capsule_base[2] == pytest.approx(0.244)
    assert np.hypot(*arm.capsule_base[:2]) == pytest.approx(0.71, abs=1e-3)
    z_axis = np.empty(9)
    mujoco.mju_quat2Mat(z_axis, arm.reference_quat)
    np.testing.assert_allclose(z_axis.reshape(3, 3)[:, 2], [0, 0, -1], atol=1e-12)


def test_ee_pose_is_mujoco_forward_kinematics(arm):
    q = uniform_joint_goals(50, torch.Generator().manual_seed(0)).double()
    pos, quat = arm.ee_pose(q.reshape(5, 10, 7))
    assert pos.shape == (5, 10, 3) and quat.shape == (5, 10, 4)
    data = mujoco.MjData(arm.model)
    for i, qi in enumerate(q.numpy()):
        data.qpos[:] = qi
        mujoco.mj_forward(arm.model, data)
        np.testing.assert_array_equal(pos.reshape(-1, 3)[i].numpy(), data.site_xpos[0])
        np.testing.assert_allclose(
            np.abs(quat.reshape(-1, 4)[i].numpy() @ data.sensordata[3:7]), 1.0, atol=1e-12
        )


def test_validity_rule(arm):
    q0 = torch.tensor([Q0])
    assert arm.is_valid(q0).item()
    # Turning the base by 0.1 rad swings the end effector ~7 cm sideways: out of the capsule.
    assert not arm.is_valid(q0 + torch.tensor([0.1, 0, 0, 0, 0, 0, 0])).item()
    # Turning the last joint keeps the position but rotates the tool beyond 0.25 rad.
    assert arm.is_valid(q0 + torch.tensor([0, 0, 0, 0, 0, 0, 0.2])).item()
    assert not arm.is_valid(q0 + torch.tensor([0, 0, 0, 0, 0, 0, 0.3])).item()
    wider = ArmModel(orientation_tolerance=0.35)
    assert wider.is_valid(q0 + torch.tensor([0, 0, 0, 0, 0, 0, 0.3])).item()
    beyond_limit = q0.clone()
    beyond_limit[0, 1] = math.radians(121)
    assert not arm.is_valid(beyond_limit).item()


def test_valid_goals_are_valid_spread_and_seeded(arm):
    goals = arm.sample_valid_goals(600, torch.Generator().manual_seed(0))
    assert goals.shape == (600, 7) and goals.dtype == torch.float32
    assert arm.is_valid(goals).all()
    height = arm.height_fraction(goals)
    cells = torch.unique((height * 32).floor().clamp(0, 31))
    assert len(cells) >= 0.8 * 32
    assert height.min() < 0.1 and height.max() > 0.9
    # Spread along the arm's self-motion, not one IK branch.
    assert goals.std(0).min() > 0.05
    again = sample_valid_goals(600, torch.Generator().manual_seed(0))
    other = sample_valid_goals(600, torch.Generator().manual_seed(1))
    assert torch.equal(goals, again) and not torch.equal(goals, other)


def test_uniform_joint_goals_are_mostly_invalid(arm):
    q = uniform_joint_goals(20000, torch.Generator().manual_seed(0))
    assert (q >= torch.tensor(arm.joint_low, dtype=torch.float32)).all()
    assert (q <= torch.tensor(arm.joint_high, dtype=torch.float32)).all()
    assert 1 - valid_fraction(q) > 0.99


def test_goal_space_protocol():
    env = BatchedArmEnv(num_envs=2)
    goals = env.sample_valid_goals(64, torch.Generator().manual_seed(0))
    cells = env.coverage_cells(goals.reshape(8, 8, 7))
    assert cells.shape == (8, 8) and cells.dtype == torch.long
    expected = (env.arm.height_fraction(goals.double()) * 32).floor().clamp(0, 31).long()
    assert torch.equal(cells.reshape(-1), expected) and env.num_coverage_cells == 32
    assert env.coverage_cells(torch.tensor(Q0)).item() == 0
    bad = env.sample_uniform_states(16, torch.Generator().manual_seed(0))
    assert set(bad.keys()) == {"qpos", "achieved_goal"} and bad.batch_size == (16,)
    assert (env.coverage_cells(bad["achieved_goal"]) == -1).all()
    xy = env.goal_plot_xy(goals)
    assert xy.shape == (64, 2)
    assert (xy[:, 0].abs() <= env.arm.capsule_radius + 1e-6).all()
    assert (xy[:, 1] >= -1e-6).all() and (xy[:, 1] <= env.arm.capsule_height + 1e-6).all()
    ax = Figure().add_subplot()
    env.plot_background(ax)
    assert ax.lines


def test_rendering(tmp_path, arm):
    physics = ArmPhysics.from_asset()
    physics.set_joint_positions(arm.q0)
    plain = render_rgb(physics, arm, 160, 120)
    assert plain.shape == (120, 160, 3) and plain.dtype == np.uint8 and plain.std() > 0
    points = arm.capsule_base + np.linspace([0, 0, 0], [0, 0, arm.capsule_height], 20)
    changed = (render_rgb(physics, arm, 160, 120, points=points) != plain).any(-1)
    assert changed.sum() > 20
    goals = sample_valid_goals(20, torch.Generator().manual_seed(0))
    path = save_capsule_png(tmp_path / "fig" / "goals.png", ee_pose(goals)[0], width=96, height=64)
    assert Image.open(path).size == (96, 64)
    env = BatchedArmEnv(num_envs=2)
    assert env.render_rgb(1, 32, 24).shape == (24, 32, 3)


@pytest.mark.parametrize(
    "kwargs, word",
    [
        ({"capsule_radius": 0.0}, "capsule_radius"),
        ({"capsule_radius": -0.04}, "capsule_radius"),
        ({"capsule_height": float("nan")}, "capsule_height"),
        ({"orientation_tolerance": 0}, "orientation_tolerance"),
    ],
)
def test_bad_capsule_raises(kwargs, word):
    with pytest.raises(ValueError, match=word):
        ArmModel(**kwargs)


def test_bad_configurations_raise(arm):
    with pytest.raises(ValueError, match="shape"):
        arm.is_valid(torch.zeros(3, 6))
    with pytest.raises(ValueError, match="NaN"):
        arm.ee_pose(torch.full((7,), float("nan")))
    with pytest.raises(ValueError, match="non-negative integer"):
        arm.sample_valid_goals(-1)
    with pytest.raises(ValueError, match="qpos is outside the joint limits: joint 3"):
        arm.check_state(np.array([0, 0, 0, 2.2, 0, 0, 0]))
    with pytest.raises(ValueError, match="points"):
        render_rgb(ArmPhysics.from_asset(), arm, 32, 24, points=np.zeros((2, 2)))
