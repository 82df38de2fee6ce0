"""BatchedArmEnv: N arms on MuJoCo's batch thread pool, the same trajectories as ArmEnv."""

import inspect
import math
from pathlib import Path

import pytest
import torch
import yaml
from tensordict import TensorDict
from torchrl.envs import SerialEnv, check_env_specs

from agrl.envs import ArmEnv, BatchedArmEnv
from agrl.envs.arm_model import Q0
from agrl.factories import STAGE_KEYS

CONFIG = Path(__file__).parents[2] / "agrl" / "conf" / "env" / "arm_capsule.yaml"
START = torch.tensor(Q0, dtype=torch.float32)


class ReplayActions:
    """Replays a fixed action table, so that two envs can be fed the same actions."""

    def __init__(self, actions: torch.Tensor) -> None:
        self.actions, self.t = actions, 0

    def __call__(self, td):
        td.set("action", self.actions[:, self.t])
        self.t += 1
        return td


def uniform_actions(n, steps, seed=0):
    return torch.rand(n, steps, 7, generator=torch.Generator().manual_seed(seed)) * 2 - 1


def test_specs_and_config():
    env = BatchedArmEnv(num_envs=3, max_steps=10)
    check_env_specs(env)
    td = env.reset()
    assert td.batch_size == (3,) and td.device == env.device
    assert td["observation"].shape == (3, 7) and td["achieved_goal"].dtype == torch.float32
    assert set(env.state_spec.keys()) == {"qpos"} and env.state_spec["qpos"].shape == (3, 7)
    # Besides the stages' own keys, the Hydra config holds exactly the constructor's keyword
    # options, with their defaults.
    cfg = yaml.safe_load(CONFIG.read_text())
    cfg.pop("defaults")  # Hydra's: the arm's default reward, not a key
    cfg = {k: v for k, v in cfg.items() if k not in STAGE_KEYS or k == "name"}
    params = inspect.signature(BatchedArmEnv.__init__).parameters
    defaults = {k: p.default for k, p in params.items() if k not in ("self", "num_envs", "device")}
    assert cfg.pop("name") == "arm" and cfg == defaults
    built = BatchedArmEnv(num_envs=2, device="cpu", **cfg)
    assert built.max_steps == 200 and built.arm.capsule_radius == 0.04


def test_zero_action_holds_the_pose():
    env = BatchedArmEnv(num_envs=4, max_steps=100)
    td = env.reset()
    td["action"] = torch.zeros(4, 7)
    for _ in range(10):
        td = env.step(td)["next"].set("action", torch.zeros(4, 7))
        assert torch.equal(td["observation"], START.expand(4, 7))
    # After motion, the stiff velocity servo stops within one step.
    td["action"] = torch.tensor([[0, 0, 0, 0, 0, 0, 1.0]]).expand(4, 7)
    poses = [env.step(td)["next", "observation"]]
    for _ in range(3):
        td = env.step(td.set("action", torch.zeros(4, 7)))["next"]
        poses.append(td["observation"])
    drift = [(b - a).abs().max().item() for a, b in zip(poses, poses[1:])]
    assert drift[0] < 1e-5 and drift[1] < 1e-9 and drift[2] < 1e-12


def test_random_policy_never_leaves_the_capsule():
    env = BatchedArmEnv(num_envs=50, max_steps=200)
    td = env.rollout(200, ReplayActions(uniform_actions(50, 200)), break_when_any_done=False)
    reached = td["next", "observation"]
    assert reached.shape == (50, 200, 7)  # 10^4 transitions
    assert env.is_valid_goal(reached).all()
    rejected = (reached[:, 1:] == reached[:, :-1]).all(-1).float().mean()
    moved = (reached[:, 1:] != reached[:, :-1]).any(-1).float().mean()
    assert rejected > 0.05 and moved > 0.5  # the arms move, and the capsule stops them


def test_set_state_round_trip_and_partial_reset():
    env = BatchedArmEnv(num_envs=4, max_steps=5)
    goals = env.sample_valid_goals(4, torch.Generator().manual_seed(0))
    td = env.reset(TensorDict({"qpos": goals}, batch_size=[4]), set_state=True)
    assert torch.equal(td["qpos"], goals) and torch.equal(td["observation"], goals)
    for _ in range(2):
        td = env.step(td.set("action", torch.zeros(4, 7)))["next"]
    assert torch.equal(td["observation"], goals)
    # Reset arms 1 and 3 to the start; arms 0 and 2 keep their state and step count.
    mask = torch.tensor([[False], [True], [False], [True]])
    td = env.reset(TensorDict({"_reset": mask}, batch_size=[4]))
    assert torch.equal(td["qpos"][[1, 3]], START.expand(2, 7))
    for _ in range(3):
        td = env.step(td.set("action", torch.zeros(4, 7)))["next"]
        assert torch.equal(td["qpos"][[0, 2]], goals[[0, 2]])
        assert torch.equal(td["qpos"][[1, 3]], START.expand(2, 7))
    assert td["truncated"].squeeze(-1).tolist() == [True, False, True, False]
    # set_state restores only the arms of the mask.
    td = env.reset(
        TensorDict({"_reset": mask, "qpos": goals.flip(0)}, batch_size=[4]), set_state=True
    )
    assert torch.equal(td["qpos"][[1, 3]], goals.flip(0)[[1, 3]])
    td = env.step(td.set("action", torch.zeros(4, 7)))["next"]
    assert torch.equal(td["qpos"][[0, 2]], goals[[0, 2]])
    assert torch.equal(td["qpos"][[1, 3]], goals.flip(0)[[1, 3]])


def test_same_trajectories_as_arm_env():
    n, steps, max_steps = 3, 130, 60
    actions = uniform_actions(n, steps, seed=1)
    actions[..., 1] = 0.5 * actions[..., 1] + 0.5  # lean forward: many rejected steps
    batched = BatchedArmEnv(num_envs=n, max_steps=max_steps)
    serial = SerialEnv(n, lambda: ArmEnv(max_steps=max_steps))
    goals = batched.sample_valid_goals(n, torch.Generator().manual_seed(2))
    runs = []
    for env in (batched, serial):
        start = env.reset(TensorDict({"qpos": goals}, batch_size=[n]), set_state=True)
        runs.append(
            env.rollout(
                steps,
                ReplayActions(actions),
                tensordict=start,
                auto_reset=False,
                break_when_any_done=False,
            )
        )
    serial.close()
    ours, theirs = runs
    assert torch.equal(ours["next", "observation"], theirs["next", "observation"])
    assert torch.equal(ours["next", "truncated"], theirs["next", "truncated"])
    assert ours["next", "truncated"].sum() == n * (steps // max_steps)
    assert (ours["next", "observation"] != ours["observation"]).any()


def test_set_seed_seeds_the_goal_sampler():
    a, b = BatchedArmEnv(2), BatchedArmEnv(2)
    a.set_seed(7)
    b.set_seed(7)
    assert torch.equal(a.sample_valid_goals(5), b.sample_valid_goals(5))
    assert not torch.equal(a.sample_valid_goals(5), b.sample_valid_goals(5, torch.Generator()))


def test_bad_input_raises():
    env = BatchedArmEnv(num_envs=2)
    td = env.reset()
    with pytest.raises(ValueError, match=r"action must have shape \(2, 7\)"):
        env.step(td.set("action", torch.zeros(2, 6)))
    with pytest.raises(ValueError, match="NaN"):
        env.step(td.set("action", torch.tensor([[0.0] * 7, [float("nan")] * 7])))
    outside = START.repeat(2, 1)
    outside[1, 4] = math.radians(175)
    with pytest.raises(ValueError, match="joint limits: joint 4 of row 1"):
        env.reset(TensorDict({"qpos": outside}, batch_size=[2]), set_state=True)
    with pytest.raises(ValueError, match=r"qpos must have shape \(2, 7\)"):
        env.reset(TensorDict({"qpos": torch.zeros(2, 6)}, batch_size=[2]), set_state=True)
    with pytest.raises(ValueError, match="'qpos'"):
        env.reset(TensorDict({}, batch_size=[2]), set_state=True)
    with pytest.raises(ValueError, match="capsule_radius"):
        BatchedArmEnv(2, capsule_radius=0.0)
    with pytest.raises(ValueError, match="num_envs"):
        BatchedArmEnv(0)
    with pytest.raises(ValueError, match="max_steps"):
        BatchedArmEnv(2, max_steps=-3)
