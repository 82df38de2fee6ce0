import math

import torch
from torchrl.envs import Compose, TransformedEnv
from torchrl.envs.utils import check_env_specs

from agrl.envs import DiffDriveEnv
from agrl.modules import GoalTransform, IdentityGoalModel, RobotFrameGoal


def test_the_offset_is_rotated_into_the_heading_frame_and_scaled():
    frame = RobotFrameGoal(scale=100.0)
    pose = torch.tensor([[100.0, 100.0, math.pi / 2], [0.0, 0.0, 0.0]])  # facing +y, +x
    goal = torch.tensor([[100.0, 150.0], [0.0, -50.0]])
    # straight ahead of the first robot, to the right (-y in its frame) of the second
    assert torch.allclose(
        frame.relative_goal(pose, goal), torch.tensor([[0.5, 0.0], [0.0, -0.5]]), atol=1e-6
    )


def test_without_rotation_it_is_the_plain_offset_over_all_goal_features():
    frame = RobotFrameGoal(scale=0.5, pose_key="achieved_goal", rotate=False)
    joints = torch.tensor([[0.1, 0.2, 0.3]])
    target = torch.tensor([[0.6, 0.2, -0.2]])
    assert torch.allclose(frame.relative_goal(joints, target), torch.tensor([[1.0, 0.0, -1.0]]))


def test_the_specs_grow_by_the_offset_width():
    model = IdentityGoalModel(2, low=[0.0, 0.0], high=[600.0, 600.0])
    for rotate, key in ((True, "state"), (False, "achieved_goal")):
        frame = RobotFrameGoal(scale=100.0, pose_key=key, rotate=rotate)
        env = TransformedEnv(DiffDriveEnv(num_envs=3), Compose(GoalTransform(model, seed=0), frame))
        check_env_specs(env)
        assert env.observation_spec["observation"].shape == (3, 6)
