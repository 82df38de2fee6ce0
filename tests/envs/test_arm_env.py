"""ArmEnv: the dm_control arm task behind TorchRL's DMControlWrapper."""

import math

import numpy as np
import pytest
import torch
from dm_control.rl import control
from torchrl.envs import check_env_specs

from agrl.envs import ArmEnv
from agrl.envs.arm_model import Q0, ArmModel
from agrl.envs.arm_task import make_arm_environment


@pytest.fixture(scope="module")
def env():
    return ArmEnv(max_steps=20)


def step(env, td, action):
    td["action"] = torch.as_tensor(action, dtype=torch.float32)
    return env.step(td)["next"]


def test_is_a_dm_control_environment(env):
    assert isinstance(env._env, control.Environment)
    check_env_specs(env)
    td = env.reset()
    for key in ("observation", "achieved_goal", "qpos"):
        assert td[key].dtype == torch.float32
        torch.testing.assert_close(td[key], torch.tensor(Q0, dtype=torch.float32))
    assert set(env.state_spec.keys()) == {"qpos"}
    assert env.goal_dim == 7


def test_zero_action_holds_the_pose(env):
    td = env.reset()
    for _ in range(15):
        td = step(env, td, torch.zeros(7))
        assert torch.equal(td["observation"], torch.tensor(Q0, dtype=torch.float32))
    assert td["reward"].item() == 0.0


def test_action_is_a_velocity_command(env):
    td = env.reset()
    velocity = env.arm.velocity_limits[6]
    # Joint 7 turns the tool about its own axis: the flange stays put, only the angle changes.
    for _ in range(5):
        td = step(env, td, [0, 0, 0, 0, 0, 0, 1])
    assert td["observation"][6].item() == pytest.approx(5 * 0.01 * velocity, rel=1e-3)


def test_leaving_the_capsule_is_rejected(env):
    td = env.reset()
    # Turning the base swings the flange sideways 1 cm per step: out of a 4 cm capsule
    # after four steps, so later steps are undone.
    positions = []
    for _ in range(8):
        td = step(env, td, [1, 0, 0, 0, 0, 0, 0])
        positions.append(td["observation"][0].item())
    assert positions[0] > Q0[0]
    assert len(set(positions[-3:])) == 1
    assert env.is_valid_goal(td["observation"]).item()
    assert not env.is_valid_goal(td["observation"] + torch.tensor([0.0148, 0, 0, 0, 0, 0, 0]))


def test_time_limit_is_truncation():
    for max_steps in (3, 7):  # 7 * 0.01 / 0.01 > 7 in floating point
        env = ArmEnv(max_steps=max_steps)
        td = env.rollout(max_steps + 5, break_when_any_done=True)
        assert td.shape == (max_steps,)
        assert td["next", "truncated"][-1].item() and not td["next", "terminated"].any()
        assert not td["next", "done"][:-1].any()


def test_set_state_round_trip(env):
    goal = env.sample_valid_goals(1, torch.Generator().manual_seed(3))[0]
    td = env.reset(env.reset().set("qpos", goal), set_state=True)
    assert torch.equal(td["qpos"], goal) and torch.equal(td["achieved_goal"], goal)
    td = step(env, td, torch.zeros(7))
    assert torch.equal(td["observation"], goal)
    # A plain reset goes back to the start.
    assert torch.equal(env.reset()["qpos"], torch.tensor(Q0, dtype=torch.float32))


def test_set_seed_seeds_the_goal_sampler():
    a, b = ArmEnv(), ArmEnv()
    a.set_seed(5)
    b.set_seed(5)
    assert torch.equal(a.sample_valid_goals(4), b.sample_valid_goals(4))


def test_bad_input_raises(env):
    td = env.reset()
    with pytest.raises(ValueError, match="action must have shape"):
        step(env, td, torch.zeros(6))
    env.reset()
    with pytest.raises(ValueError, match="NaN"):
        step(env, td, torch.full((7,), float("nan")))
    outside = torch.tensor(Q0)
    outside[1] = math.radians(125)
    with pytest.raises(ValueError, match="joint limits: joint 1"):
        env.reset(env.reset().set("qpos", outside.float()), set_state=True)
    with pytest.raises(ValueError, match="'qpos'"):
        env.reset(env.reset().exclude("qpos"), set_state=True)
    with pytest.raises(ValueError, match="capsule_radius"):
        ArmEnv(capsule_radius=-1)
    with pytest.raises(ValueError, match="max_steps"):
        make_arm_environment(ArmModel(), max_steps=0)


def test_dm_control_task_alone():
    environment = make_arm_environment(ArmModel(), max_steps=3)
    first = environment.reset()
    assert first.first() and np.array_equal(first.observation["qpos"], np.float32(Q0))
    steps = [environment.step(np.zeros(7, np.float32)) for _ in range(3)]
    assert [s.last() for s in steps] == [False, False, True] and steps[-1].discount == 1.0
