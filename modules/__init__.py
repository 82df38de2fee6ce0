"""Reusable TorchRL / TensorDict parts of agrl (importable alone as ``agrl.modules``).

One subpackage per concept of the method, each re-exported here:

- :mod:`agrl.modules.explore`: Go-Explore (archive, cell rules, selectors, collector),
  the uniform-sampling baseline and coverage;
- :mod:`agrl.modules.goals`: goal-space models (VAE, VQ-VAE, identity), their losses,
  training, saving, metrics and the training-goal samplers;
- :mod:`agrl.modules.learn`: the goal transform and its rewards, the robot-frame goal, the
  TD3 actor-critic (an MLP or MRN critic) and update, hindsight relabelling, multi-step
  transitions, the geodesic training reward;
- :mod:`agrl.modules.plan`: shortest paths through the archive and waypoint following.
"""

from agrl.modules.explore import *  # noqa: F403
from agrl.modules.explore import __all__ as _explore
from agrl.modules.goals import *  # noqa: F403
from agrl.modules.goals import __all__ as _goals
from agrl.modules.learn import *  # noqa: F403
from agrl.modules.learn import __all__ as _learn
from agrl.modules.plan import *  # noqa: F403
from agrl.modules.plan import __all__ as _plan

__all__ = [*_explore, *_goals, *_learn, *_plan]
