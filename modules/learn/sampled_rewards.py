"""The rewards of sampled transitions, kept consistent with what they are learned for."""

from __future__ import annotations

from tensordict import TensorDictBase
from tensordict.utils import NestedKey

from agrl.modules.learn.goal_transform import GoalTransform
from agrl.modules.learn.n_step import STEPS_KEY, NStepTransitions, window_return


class SampledRewards:
    """Recomputes the rewards of sampled transitions when the stored ones may be stale.

    The exp reward's temperature can follow a schedule: ``sigma2`` times ``decay`` every
    ``decay_episodes`` training episodes (the original code's annealing; a decay of 1 keeps
    it constant). While it anneals, the rewards of sampled transitions are recomputed with
    the current temperature from their stored achieved goals and code (as the original
    rescales its stored rewards), so old transitions never carry a stale reward. On n-step
    transitions they are recomputed from the achieved goals of the steps ahead whenever they
    may differ from the stored sums: while annealing, and after hindsight relabelling (whose
    own reward is that of one step).

    Args:
        goal: the training env's goal transform (it computes the rewards and holds the
            temperature its episodes are rewarded with).
        episode_steps: env steps per training episode.
        sigma2: the temperature at the start.
        decay: its factor per period (1.0: constant).
        decay_episodes: the period, in training episodes.
        n_step: the n-step transitions stored, or None for one-step ones.
        relabelled: whether sampled goals are relabelled (hindsight), which rewrites an
            n-step transition's reward with that of one step.

    Example:
        >>> from agrl.modules import GoalTransform, IdentityGoalModel
        >>> goal = GoalTransform(IdentityGoalModel(2), "exp", sigma2=100.0)
        >>> rewards = SampledRewards(goal, episode_steps=200, sigma2=100.0, decay=0.5,
        ...                          decay_episodes=10)
        >>> rewards.update(200 * 25)  # after 25 episodes: halved twice
        25.0
        >>> rewards.keys  # what a replay buffer must keep to recompute them
        ['goal', ('next', 'achieved_goal')]
    """

    def __init__(
        self,
        goal: GoalTransform,
        episode_steps: int,
        sigma2: float,
        decay: float = 1.0,
        decay_episodes: int = 1,
        n_step: NStepTransitions | None = None,
        relabelled: bool = False,
    ) -> None:
        self.goal = goal
        self.episode_steps = int(episode_steps)
        self.base = float(sigma2)
        self.decay = float(decay)
        self.period = int(decay_episodes)
        self.n_step = n_step
        self.recomputes = self.anneals or (n_step is not None and relabelled)

    @property
    def anneals(self) -> bool:
        """Whether the temperature changes over the run."""
        return self.decay != 1.0

    @property
    def keys(self) -> list[NestedKey]:
        """What a transition must keep for its reward to be recomputed."""
        if not self.recomputes:
            return []
        return ["goal", ("next", "achieved_goal"), *(self.n_step.keys if self.n_step else [])]

    def sigma2(self, frames: int) -> float:
        """The temperature after ``frames`` training env steps (whole episodes)."""
        return self.base * self.decay ** (frames // self.episode_steps // self.period)

    def update(self, frames: int) -> float:
        """Sets the goal transform's temperature for the episodes after ``frames``."""
        self.goal.sigma2 = self.sigma2(frames)
        return self.goal.sigma2

    def fresh(self, batch: TensorDictBase) -> TensorDictBase:
        """``batch`` with its rewards recomputed (when they may be stale)."""
        if not self.recomputes:
            return batch
        code = batch.get("goal")
        if self.n_step is None:
            reward = self.goal.compute_reward(batch.get(("next", "achieved_goal")), code)
        else:
            window = batch.get(self.n_step.window_key)
            codes = code.unsqueeze(-2).expand(*window.shape[:-1], code.shape[-1])
            rewards = self.goal.compute_reward(window, codes)
            reward = window_return(rewards, batch.get(STEPS_KEY), self.n_step.gamma)
        batch.set(("next", "reward"), reward)
        return batch
