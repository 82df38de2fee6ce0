import pytest
import torch
from tensordict.nn import TensorDictModule
from torchrl.envs import Compose, TransformedEnv

from agrl.envs import DiffDriveEnv
from agrl.modules import (
    GoalTransform,
    IdentityGoalModel,
    RobotFrameGoal,
    WaypointGoals,
)

MODEL = IdentityGoalModel(2, low=[0.0, 0.0], high=[600.0, 600.0])


def _env(num_envs, reach_radius=12.0):
    follower = WaypointGoals(MODEL, reach_radius=reach_radius)
    env = TransformedEnv(
        DiffDriveEnv(num_envs=num_envs),
        Compose(GoalTransform(MODEL, seed=0), follower, RobotFrameGoal()),
    )
    return env, follower


def _forward(num_envs):
    """Both wheels full ahead: the robot drives along +x from (500, 500), 5 units a step."""
    return TensorDictModule(lambda obs: torch.ones(num_envs, 2), ["observation"], ["action"])


def test_each_waypoint_is_the_goal_until_reached_and_the_last_is_kept():
    env, follower = _env(2)
    follower.set_waypoints(
        torch.tensor([[[530.0, 500.0], [560.0, 500.0]], [[400.0, 500.0], [300.0, 500.0]]])
    )
    td = env.rollout(12, _forward(2), break_when_any_done=False)
    x = td["next", "achieved_goal"][0, :, 0]
    reached_first = int((x >= 530.0 - 12.0).nonzero()[0])  # x = 520 after step 4
    goal_x = td["next", "goal_state"][0, :, 0]
    assert (goal_x[:reached_first] == 530.0).all()
    assert (goal_x[reached_first:] == 560.0).all()  # the target, kept after passing it
    assert torch.equal(td["next", "goal"][0], td["next", "goal_state"][0])  # identity codes
    assert (td["next", "goal_state"][1, :, 0] == 400.0).all()  # never reached: kept
    # transforms after the follower see the current waypoint
    frame = RobotFrameGoal().relative_goal(td["next", "state"], td["next", "goal_state"])
    assert torch.allclose(td["next", "observation"][..., -2:], frame)


def test_reset_starts_again_from_the_first_waypoint():
    env, follower = _env(1)
    follower.set_waypoints(torch.tensor([[[505.0, 500.0], [300.0, 500.0]]]))
    env.rollout(3, _forward(1))
    td = env.reset()
    assert td["goal_state"].tolist() == [[505.0, 500.0]]


def test_partial_reset_restarts_only_the_reset_robots():
    env, follower = _env(2)
    follower.set_waypoints(torch.tensor([[[505.0, 500.0], [300.0, 500.0]]]).expand(2, 2, 2))
    td = env.rollout(3, _forward(2))[..., -1]["next"]
    td.set("_reset", torch.tensor([[True], [False]]))
    td = env.reset(td)
    assert td["goal_state"][:, 0].tolist() == [505.0, 300.0]


def test_missing_or_mismatched_waypoints_are_refused():
    env, follower = _env(2)
    with pytest.raises(ValueError, match="call set_waypoints"):
        env.reset()
    follower.set_waypoints(torch.zeros(3, 1, 2))
    with pytest.raises(ValueError, match=r"batch \(3,\), but the env's batch is \(2,\)"):
        env.reset()
    with pytest.raises(ValueError, match=r"\[\*batch, K, 2\]"):
        follower.set_waypoints(torch.zeros(2, 3))
    with pytest.raises(ValueError, match="reach_radius"):
        WaypointGoals(MODEL, reach_radius=0.0)
