"""Training rewards that know the way round obstacles: the distance through explored space.

A reward that falls with the straight distance to the goal (``mse``, ``exp``, ``distance``)
has a local optimum in front of every obstacle between the robot and its goal: pushing
straight at the goal. The exploration archive knows the detour: the shortest path through
its linked cells (:meth:`~agrl.modules.ArchivePlanner.distances`). :class:`GeodesicReward`
uses that distance ``d(s, g)`` on the transitions a learner samples, in one of two ways:

- ``"shaping"``: potential-based shaping (Ng, Harada and Russell, 1999),
  ``r + gamma * Phi(s', g) - Phi(s, g)`` with ``Phi(s, g) = -d(s, g) / scale``. The learner
  is paid for progress along the detour, and the optimal policy of the original reward is
  unchanged (the added terms telescope to ``-Phi(s_0, g)`` over an episode);
- ``"reward"``: the reward replaced by ``-d(s', g) / scale``.

It rewrites sampled batches rather than the env's reward, after the replay buffer has
relabelled their goals (HER), so relabelled goals are shaped with their own distances. On
n-step transitions (:class:`~agrl.modules.NStepTransitions`) the shaping is that of the k
steps, ``gamma^k * Phi(s_{t+k}, g) - Phi(s_t, g)``, and the plain reward the discounted sum
over the steps' achieved goals.

:class:`GeodesicFeatures` hands the same distance, and the direction it falls in, to the
critic as inputs (the actor never sees them), also on sampled batches after relabelling.
Where both rewrite a batch, the features go first and write their distances
(``distance_key``) for the reward to read: each distance is looked up once.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey

from agrl.modules.learn.n_step import STEPS_KEY, WINDOW_KEY, window_return

GEODESIC_MODES = ("none", "shaping", "reward")
GEODESIC_FEATURES = 3  # the distance, and the direction of the way in the robot's frame
GEODESIC_DISTANCE_KEY = "geodesic_distance"  # the features' distances, which the reward reads


class GeodesicReward:
    """Rewrites the rewards of sampled transitions with the distance through explored space.

    Args:
        distance: ``(starts, targets) -> [...]`` distances between goal features
            ``[..., goal_dim]``, e.g. :meth:`agrl.modules.ArchivePlanner.distances`.
        mode: ``"shaping"`` (add ``gamma * Phi(s', g) - Phi(s, g)``) or ``"reward"``
            (replace the reward by ``-d(s', g) / scale``).
        gamma: the learner's discount; shaping keeps the optimal policy only with the
            discount of the TD target.
        scale: distance (goal-feature units) per unit of potential or reward.
        achieved_goal_key: the goal features of ``s`` (and, under ``"next"``, of ``s'``).
        goal_state_key: the goal's features (the decoded goal the reward compares with).
        reward_key: the reward rewritten.
        terminated_key: where an episode ends for good, the potential of ``s'`` is 0.
        window_key: on n-step transitions, the achieved goals of the steps ahead (with
            ``"steps_to_next_obs"``); transitions without it are one-step.
        distance_key: where the batch already holds ``d(s, g)`` (and, under ``"next"``,
            ``d(s', g)``), ``[..., 1]``, written by a :class:`GeodesicFeatures` with the same
            distance that ran first: read rather than looked up again (None: looked up).
            The plain reward of n-step transitions, a sum over the steps, still looks up.

    Raises:
        ValueError: an unknown ``mode``, a non-positive ``scale`` or ``gamma`` outside (0, 1].

    Example:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from agrl.modules import ArchivePlanner, GeodesicReward
        >>> # explored states around the unexplored square (1, 3)^2
        >>> grid = torch.cartesian_prod(torch.arange(0.0, 4.5, 0.5), torch.arange(0.0, 4.5, 0.5))
        >>> planner = ArchivePlanner(
        ...     grid[~((grid > 1) & (grid < 3)).all(-1)], 0.6, 1.0, clearance_weight=0.0
        ... )
        >>> shaping = GeodesicReward(planner.distances, "shaping", gamma=1.0, scale=1.0)
        >>> step = {  # from (0, 2) to (0, 1.5), round the square toward (4, 2)
        ...     "achieved_goal": torch.tensor([[0.0, 2.0]]),
        ...     "goal_state": torch.tensor([[4.0, 2.0]]),
        ...     "next": {
        ...         "achieved_goal": torch.tensor([[0.0, 1.5]]),
        ...         "reward": torch.zeros(1, 1),
        ...         "terminated": torch.zeros(1, 1, dtype=torch.bool),
        ...     },
        ... }
        >>> batch = TensorDict(step, batch_size=[1])
        >>> round(float(shaping(batch)["next", "reward"]), 2)  # moving along the detour pays
        0.5
    """

    def __init__(
        self,
        distance: Callable[[torch.Tensor, torch.Tensor], torch.Tensor],
        mode: str,
        gamma: float,
        scale: float,
        *,
        achieved_goal_key: NestedKey = "achieved_goal",
        goal_state_key: NestedKey = "goal_state",
        reward_key: NestedKey = ("next", "reward"),
        terminated_key: NestedKey = ("next", "terminated"),
        window_key: NestedKey = WINDOW_KEY,
        distance_key: NestedKey | None = None,
    ) -> None:
        if mode not in GEODESIC_MODES[1:]:
            raise ValueError(f"mode={mode!r}: expected one of {GEODESIC_MODES[1:]}")
        if not scale > 0:
            raise ValueError(f"scale must be positive, got {scale!r}")
        if not 0 < gamma <= 1:
            raise ValueError(f"gamma must be in (0, 1], got {gamma!r}")
        self.distance = distance
        self.mode = mode
        self.gamma = float(gamma)
        self.scale = float(scale)
        self.achieved_goal_key = achieved_goal_key
        self.goal_state_key = goal_state_key
        self.reward_key = reward_key
        self.terminated_key = terminated_key
        self.window_key = window_key
        self.distance_key = distance_key

    @property
    def keys(self) -> list[NestedKey]:
        """The entries of a transition it reads (a replay buffer must store them); the plain
        reward replaces the transition's reward without reading it."""
        keys = [self.goal_state_key, ("next", self.achieved_goal_key)]
        if self.mode == "shaping":
            keys += [self.achieved_goal_key, self.terminated_key, self.reward_key]
        return keys

    def potential(self, achieved_goal: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        """``Phi(s, g) = -d(s, g) / scale``, ``[..., 1]``."""
        return -self.distance(achieved_goal, goal).unsqueeze(-1) / self.scale

    @torch.no_grad()
    def __call__(self, batch: TensorDictBase) -> TensorDictBase:
        """``batch`` with its rewards rewritten (in place)."""
        goal = batch.get(self.goal_state_key)
        steps = batch.get(STEPS_KEY, None)
        if self.mode == "reward":
            if steps is None and self.distance_key is not None:
                reward = -batch.get(("next", self.distance_key)) / self.scale
            elif steps is None:
                reward = self.potential(batch.get(("next", self.achieved_goal_key)), goal)
            else:
                window = batch.get(self.window_key)
                rewards = self.potential(window, goal.unsqueeze(-2).expand_as(window))
                reward = window_return(rewards, steps, self.gamma)
            batch.set(self.reward_key, reward)
            return batch
        if self.distance_key is not None:
            before = -batch.get(self.distance_key) / self.scale
            after = -batch.get(("next", self.distance_key)) / self.scale
        else:
            before = batch.get(self.achieved_goal_key)
            after = batch.get(("next", self.achieved_goal_key))
            both = self.potential(torch.cat((before, after)), torch.cat((goal, goal)))
            before, after = both.chunk(2)
        discount = self.gamma if steps is None else self.gamma**steps
        kept = (~batch.get(self.terminated_key)).to(after.dtype)
        reward = batch.get(self.reward_key) + discount * kept * after - before
        batch.set(self.reward_key, reward)
        return batch


class GeodesicFeatures:
    """Adds to sampled transitions what the critic needs to know of the way to the goal.

    A critic that sees only the robot's pose and the goal must learn the distance through
    explored space and its detours itself, and a critic that misses them leads the actor
    straight at the obstacle. These features hand it the distance through explored space
    and the direction of its first leg, for ``s`` and ``s'`` alike: ``[d(s, g) / scale,
    cos, sin]``, the direction turned into the robot's frame (so the value of a turn and a
    speed is a simple function of them). Only the critic reads them, and only in training:
    the actor, which alone acts at evaluation, still gets nothing but its observation and
    the goal's code (an asymmetric actor-critic, Pinto et al., RSS 2018).

    Args:
        distances_and_directions: ``(starts, targets) -> (d [...], unit direction
            [..., 2])`` between 2-D goal features, e.g.
            :meth:`agrl.modules.ArchivePlanner.distances_and_directions`.
        scale: distance per unit of the first feature (e.g. the archive's diameter).
        achieved_goal_key: the goal features of ``s`` (and, under ``"next"``, of ``s'``).
        goal_state_key: the goal's features.
        heading_key: the robot's state, whose last entry is its heading (radians).
        features_key: where the features are written (and, under ``"next"``, those of
            ``s'``).
        distance_key: where the distances ``d(s, g)`` (and, under ``"next"``, ``d(s', g)``)
            are also written, ``[..., 1]``, for a :class:`GeodesicReward` on the same
            distance to read (None: not written).

    Raises:
        ValueError: a non-positive ``scale``.

    Example:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from agrl.modules import ArchivePlanner, GeodesicFeatures
        >>> grid = torch.cartesian_prod(torch.arange(0.0, 4.5, 0.5), torch.arange(0.0, 4.5, 0.5))
        >>> planner = ArchivePlanner(
        ...     grid[~((grid > 1) & (grid < 3)).all(-1)], 0.6, 1.0, clearance_weight=0.0
        ... )
        >>> features = GeodesicFeatures(planner.distances_and_directions, scale=10.0)
        >>> step = {  # facing east at (0.1, 2.6), with the square between it and (4, 2.6)
        ...     "achieved_goal": torch.tensor([[0.1, 2.6]]),
        ...     "state": torch.tensor([[0.1, 2.6, 0.0]]),
        ...     "goal_state": torch.tensor([[4.0, 2.6]]),
        ...     "next": {"achieved_goal": torch.tensor([[0.6, 2.6]]),
        ...              "state": torch.tensor([[0.6, 2.6, 0.0]])},
        ... }
        >>> batch = features(TensorDict(step, batch_size=[1]))
        >>> [round(x, 2) for x in batch["geodesic_features"][0].tolist()]  # ahead, to the left
        [0.45, 0.71, 0.71]
    """

    def __init__(
        self,
        distances_and_directions: Callable[
            [torch.Tensor, torch.Tensor], tuple[torch.Tensor, torch.Tensor]
        ],
        scale: float,
        *,
        achieved_goal_key: NestedKey = "achieved_goal",
        goal_state_key: NestedKey = "goal_state",
        heading_key: NestedKey = "state",
        features_key: NestedKey = "geodesic_features",
        distance_key: NestedKey | None = None,
    ) -> None:
        if not scale > 0:
            raise ValueError(f"scale must be positive, got {scale!r}")
        self.distances_and_directions = distances_and_directions
        self.scale = float(scale)
        self.achieved_goal_key = achieved_goal_key
        self.goal_state_key = goal_state_key
        self.heading_key = heading_key
        self.features_key = features_key
        self.distance_key = distance_key

    @property
    def keys(self) -> list[NestedKey]:
        """The entries of a transition it reads (a replay buffer must store them)."""
        return [
            self.goal_state_key,
            self.achieved_goal_key,
            ("next", self.achieved_goal_key),
            self.heading_key,
            ("next", self.heading_key),
        ]

    def _features(
        self, where: torch.Tensor, heading: torch.Tensor, goal: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """The features ``[..., 3]`` and distances ``[..., 1]`` at goal features ``where``
        with headings ``heading`` ``[..., 1]``, toward ``goal``."""
        distance, direction = self.distances_and_directions(where, goal)
        cos, sin = heading.cos().squeeze(-1), heading.sin().squeeze(-1)
        dx, dy = direction.unbind(-1)
        forward = cos * dx + sin * dy
        left = cos * dy - sin * dx
        return torch.stack((distance / self.scale, forward, left), -1), distance.unsqueeze(-1)

    @torch.no_grad()
    def __call__(self, batch: TensorDictBase) -> TensorDictBase:
        """``batch`` with the features of ``s`` and ``s'`` (and with ``distance_key`` their
        distances; in place)."""
        goal = batch.get(self.goal_state_key)
        where = torch.cat(
            (batch.get(self.achieved_goal_key), batch.get(("next", self.achieved_goal_key)))
        )
        heading = torch.cat(
            (batch.get(self.heading_key)[..., -1:], batch.get(("next", self.heading_key))[..., -1:])
        )
        features, distance = self._features(where, heading, torch.cat((goal, goal)))
        outputs = [(self.features_key, features)]
        if self.distance_key is not None:
            outputs.append((self.distance_key, distance))
        for key, value in outputs:
            now, after = value.chunk(2)
            batch.set(key, now)
            batch.set(("next", key), after)
        return batch

    @torch.no_grad()
    def states_only(self, batch: TensorDictBase) -> TensorDictBase:
        """``batch`` with the features of ``s`` alone (in place): all a critic that scores
        actions at ``s`` reads, for half the look-ups."""
        heading = batch.get(self.heading_key)[..., -1:]
        goal = batch.get(self.goal_state_key)
        features, _ = self._features(batch.get(self.achieved_goal_key), heading, goal)
        batch.set(self.features_key, features)
        return batch


@dataclasses.dataclass
class GeodesicRewrites:
    """The rewrites of sampled transitions by the distance through explored space, after
    relabelling: the critic's features and the reward (either None when off). The features
    go first: the reward reads the distances they write (when both share a
    ``distance_key``) instead of looking each up again.

    Example:
        >>> GeodesicRewrites().keys  # none: the batch passes unchanged
        []
    """

    features: GeodesicFeatures | None = None
    reward: GeodesicReward | None = None

    def __call__(self, batch: TensorDictBase) -> TensorDictBase:
        """``batch`` with its critic inputs and rewards rewritten (in place)."""
        for rewrite in (self.features, self.reward):
            if rewrite is not None:
                batch = rewrite(batch)
        return batch

    def critic_inputs(self, batch: TensorDictBase) -> TensorDictBase:
        """``batch`` with the critic's features of ``s`` alone (in place): what scoring
        actions at ``s`` reads (no reward, nothing of ``s'``)."""
        return batch if self.features is None else self.features.states_only(batch)

    @property
    def keys(self) -> list[NestedKey]:
        """The entries of a transition they read (a replay buffer must store them)."""
        rewrites = [rewrite for rewrite in (self.features, self.reward) if rewrite is not None]
        return [key for rewrite in rewrites for key in rewrite.keys]

    @property
    def written(self) -> list[NestedKey]:
        """The critic inputs they write (a replay buffer need not store them)."""
        if self.features is None:
            return []
        return [self.features.features_key, ("next", self.features.features_key)]
