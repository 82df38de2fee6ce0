"""Goal-conditioned learning: the goal transform (goals and rewards), the robot-frame goal,
the TD3 actor-critic (with the MRN critic) and update, hindsight relabelling, multi-step
transitions, the noiseless training robots, the rewards of sampled transitions kept current, and
the geodesic training reward and critic features."""

from agrl.modules.learn.actor_critic import make_exploration_policy, make_td3_actor_critic
from agrl.modules.learn.geodesic import GeodesicFeatures, GeodesicReward, GeodesicRewrites
from agrl.modules.learn.goal_transform import GoalTransform
from agrl.modules.learn.her import GoalRelabeler
from agrl.modules.learn.metric_residual_critic import MetricResidualCritic
from agrl.modules.learn.n_step import NStepTransitions, window_return
from agrl.modules.learn.noiseless_robots import NoiselessRobots
from agrl.modules.learn.robot_frame_goal import RobotFrameGoal
from agrl.modules.learn.sampled_rewards import SampledRewards
from agrl.modules.learn.td3_update import TD3Update

__all__ = [
    "GeodesicFeatures",
    "GeodesicReward",
    "GeodesicRewrites",
    "GoalRelabeler",
    "GoalTransform",
    "MetricResidualCritic",
    "NStepTransitions",
    "NoiselessRobots",
    "RobotFrameGoal",
    "SampledRewards",
    "TD3Update",
    "make_exploration_policy",
    "make_td3_actor_critic",
    "window_return",
]
