"""Goal sampling and goal-conditioned rewards as a TorchRL transform (paper section IV-C).

At every (partial) reset the transform draws a goal code, from the goal model's prior (the
paper's text) or from the encoder's posterior of a uniformly drawn explored state (the
original code's), and holds it for the whole episode; at every step it rewards the state
reached against that goal. The policy sees the code under ``"goal"``; the decoded target
(goal-feature units) rides along under ``"goal_state"`` for logging, evaluation and policy
features.
"""

from __future__ import annotations

from typing import Any

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.data import Composite, TensorSpec, Unbounded
from torchrl.envs import Transform

from agrl.modules.goals.base import GoalModel
from agrl.modules.goals.samplers import GoalSampler, PriorGoals

#: Reward names accepted by :class:`GoalTransform`.
REWARDS = ("mse", "log", "exp", "distance", "sparse")


class GoalTransform(Transform):
    """Samples a goal per episode from a goal model and writes the goal-conditioned reward.

    Keys written:

    - at reset, for the reset sub-envs: ``"goal"`` (a code drawn from ``sampler``: by
      default the goal model's prior, see :mod:`agrl.modules.goals.samplers`; spec
      ``goal_model.code_spec``: a latent, a one-hot or a raw target) and ``"goal_state"``
      (its decoded mean, goal-feature units). Sub-envs that are not reset keep theirs:
      TorchRL's partial-reset merge keeps their entries of the tensordict given to
      ``reset``;
    - at each step: ``"goal"`` and ``"goal_state"`` copied into ``"next"`` (fixed for the
      episode) and ``"reward"`` ``[*batch, 1]`` from ``("next", "achieved_goal")`` and the
      code (see :meth:`compute_reward`), replacing the env's own reward.

    Explicit goals (evaluation): if the tensordict given to ``env.reset`` holds ``"goal"``
    (and optionally ``"goal_state"``, e.g. the true target), those are used instead of a
    prior sample; ``"goal_state"`` is decoded from the code when absent. Both keys are in the
    env's state spec for that reason. Rollouts and collectors reset through
    ``env.maybe_reset``, which shows the transform only the reset mask, so they always
    sample. A hand-written loop should do the same: ``env.reset(td)`` with last step's
    tensordict would hand the reset sub-envs their old goals back (and a ``td`` without
    the goal entries would zero them for the others), while ``env.maybe_reset(td)`` samples
    new goals exactly where ``td`` is done.

    Rewards (``reward=``):

    - ``"mse"``: ``-||normalize(achieved_goal) - mu_s(z)||^2`` in the goal model's normalised
      space (paper eq. 7);
    - ``"log"``: ``log q(achieved_goal | z)`` under the decoder's diagonal Gaussian
      (paper eq. 6, :meth:`GoalModel.log_prob`);
    - ``"exp"``: ``exp(-||achieved_goal - mu_s(z)|| / sigma2)`` in goal-feature units (the
      original code's bounded form; :attr:`sigma2` can be changed between episodes);
    - ``"distance"``: ``-||achieved_goal - mu_s(z)||`` in goal-feature units (the original
      code's reward on the arm: the joint-space distance);
    - ``"sparse"``: ``-1`` until ``||achieved_goal - mu_s(z)|| <= threshold``, then ``0``
      (the reward of hindsight experience replay, Andrychowicz et al., NeurIPS 2017; not in
      the paper). Its values learn the number of steps to the goal, which goes around an
      obstacle, where a reward of the straight-line distance pulls against it.

    The goals come from the transform's own ``torch.Generator`` (CPU; goal models draw on it
    and move the codes to their device). Its state is part of the transform's
    ``state_dict`` (hence of ``TransformedEnv.state_dict()``), so a resumed run draws the
    same goals as an uninterrupted one.

    Args:
        goal_model: a fitted :class:`~agrl.modules.GoalModel` whose ``goal_dim`` matches the
            env's ``"achieved_goal"``; it becomes a submodule (moves with the env).
        reward: ``"mse"``, ``"log"``, ``"exp"``, ``"distance"`` or ``"sparse"``.
        seed: seed of the goal generator; ``None`` draws one from torch's global generator,
            so ``torch.manual_seed`` alone makes a run reproducible.
        sigma2: temperature of the ``"exp"`` reward, goal-feature units.
        threshold: distance at which the ``"sparse"`` reward counts the goal as reached,
            goal-feature units.
        sampler: where training goals come from (a
            :class:`~agrl.modules.GoalSampler` of ``goal_model``); ``None``: its prior.
        achieved_goal_key: key of the goal features written by the env.
        goal_key: key of the goal code.
        goal_state_key: key of the decoded target.
        reward_key: key of the reward.

    Raises:
        ValueError: unknown ``reward``, non-positive ``sigma2`` or ``threshold``, or (when
            the env's specs are built or at reset) a ``goal_dim`` that does not match the
            env's ``"achieved_goal"``.

    Example:
        >>> import torch
        >>> from torchrl.envs import TransformedEnv
        >>> from agrl.envs import DiffDriveEnv
        >>> from agrl.modules import GoalTransform, IdentityGoalModel
        >>> model = IdentityGoalModel(2, low=[0.0, 0.0], high=[600.0, 600.0])
        >>> env = TransformedEnv(DiffDriveEnv(num_envs=4), GoalTransform(model, "mse", seed=0))
        >>> td = env.rollout(3)
        >>> td["goal"].shape, td["next", "reward"].shape
        (torch.Size([4, 3, 2]), torch.Size([4, 3, 1]))
        >>> bool((td["goal"] == td["goal"][:, :1]).all())  # fixed within the episode
        True
    """

    def __init__(
        self,
        goal_model: GoalModel,
        reward: str = "mse",
        *,
        seed: int | None = None,
        sigma2: float = 100.0,
        threshold: float = 10.0,
        sampler: GoalSampler | None = None,
        achieved_goal_key: NestedKey = "achieved_goal",
        goal_key: NestedKey = "goal",
        goal_state_key: NestedKey = "goal_state",
        reward_key: NestedKey = "reward",
    ) -> None:
        if reward not in REWARDS:
            raise ValueError(f"unknown reward {reward!r}: expected one of {REWARDS}")
        if not sigma2 > 0:
            raise ValueError(f"sigma2 must be positive, got {sigma2!r}")
        if not threshold > 0:
            raise ValueError(f"threshold must be positive, got {threshold!r}")
        super().__init__(
            in_keys=[achieved_goal_key], out_keys=[goal_key, goal_state_key, reward_key]
        )
        self.goal_model = goal_model
        self.reward = reward
        self.sigma2 = float(sigma2)
        self.threshold = float(threshold)
        self.achieved_goal_key = achieved_goal_key
        self.goal_key = goal_key
        self.goal_state_key = goal_state_key
        self.reward_key = reward_key
        self.sampler = PriorGoals(goal_model) if sampler is None else sampler
        self.generator = torch.Generator()
        self.set_seed(seed)

    @property
    def sampling(self) -> str:
        """Where training goals come from: the sampler's name (``"prior"``, ...)."""
        return self.sampler.name

    def sample_goals(self, n: int) -> torch.Tensor:
        """``n`` training goal codes ``[n, code_dim]`` from the transform's generator."""
        return self.sampler.sample(n, self.generator)

    def set_seed(self, seed: int | None = None) -> int:
        """Reseeds the goal generator (``None``: a seed from torch's global generator).

        Returns:
            The seed used.
        """
        if seed is None:
            seed = int(torch.randint(0, 2**62, ()))
        self.generator.manual_seed(seed)
        return seed

    def get_extra_state(self) -> dict[str, Any]:
        return {"generator_state": self.generator.get_state()}

    def set_extra_state(self, state: dict[str, Any]) -> None:
        self.generator.set_state(state["generator_state"])

    @torch.no_grad()
    def compute_reward(self, achieved_goal: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        """The reward of goal features ``[..., goal_dim]`` for codes ``[..., code_dim]``.

        The function the transform applies at each step, for recomputing rewards after
        goal relabelling (HER) or in a replay buffer. It depends on the code only (the
        paper's ``r(s, z)``), never on ``"goal_state"``, so relabelling ``"goal"`` is enough.

        Returns:
            ``[..., 1]`` rewards.
        """
        model = self.goal_model
        if self.reward == "log":
            return model.log_prob(achieved_goal, goal).unsqueeze(-1)
        if self.reward == "mse":
            target, _ = model.decode_normalized(goal)
            return -(model.normalize(achieved_goal) - target).pow(2).sum(-1, keepdim=True)
        target, _ = model.decode(goal)
        distance = torch.linalg.vector_norm(achieved_goal - target, dim=-1, keepdim=True)
        if self.reward == "distance":
            return -distance
        if self.reward == "sparse":
            return -(distance > self.threshold).to(distance.dtype)
        return torch.exp(-distance / self.sigma2)

    @torch.no_grad()
    def _reset(
        self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase
    ) -> TensorDictBase:
        achieved_goal = tensordict_reset.get(self.achieved_goal_key)
        self._check_goal_dim(achieved_goal.shape[-1])
        goal = tensordict.get(self.goal_key, None)
        goal_state = None
        if goal is None:
            # One draw per sub-env, reset or not, keeps the generator's stream independent
            # of which sub-envs end when; TorchRL's partial-reset merge discards the rest.
            batch = tensordict_reset.batch_size
            goal = self.sample_goals(batch.numel()).reshape(*batch, self.goal_model.code_dim)
        else:
            goal_state = tensordict.get(self.goal_state_key, None)
        goal = goal.to(achieved_goal.device)
        if goal_state is None:
            goal_state, _ = self.goal_model.decode(goal)
        tensordict_reset.set(self.goal_key, goal)
        tensordict_reset.set(self.goal_state_key, goal_state.to(achieved_goal))
        return tensordict_reset

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        goal = tensordict.get(self.goal_key, None)
        if goal is None:
            raise KeyError(
                f"GoalTransform: {self.goal_key!r} is missing from the tensordict given to "
                "step; the goal is set at reset, so step from a reset tensordict"
            )
        next_tensordict.set(self.goal_key, goal)
        next_tensordict.set(self.goal_state_key, tensordict.get(self.goal_state_key))
        achieved_goal = next_tensordict.get(self.achieved_goal_key)
        next_tensordict.set(self.reward_key, self.compute_reward(achieved_goal, goal))
        return next_tensordict

    def _goal_specs(self, like: TensorSpec) -> dict[NestedKey, TensorSpec]:
        """Specs of the goal entries, batched and placed like ``like``."""
        batch = like.shape[:-1]
        code_spec = self.goal_model.code_spec
        return {
            self.goal_key: code_spec.expand(*batch, *code_spec.shape).to(like.device),
            self.goal_state_key: Unbounded(shape=like.shape, dtype=like.dtype, device=like.device),
        }

    def _achieved_goal_spec(self, observation_spec: Composite) -> TensorSpec:
        spec = observation_spec.get(self.achieved_goal_key, None)
        if spec is None:
            raise ValueError(
                f"GoalTransform needs the env to write {self.achieved_goal_key!r}; its "
                f"observation spec has {list(observation_spec.keys(True, True))}"
            )
        self._check_goal_dim(spec.shape[-1])
        return spec

    def _check_goal_dim(self, env_goal_dim: int) -> None:
        if env_goal_dim != self.goal_model.goal_dim:
            raise ValueError(
                f"goal model goal_dim={self.goal_model.goal_dim} does not match the env's "
                f"{self.achieved_goal_key!r} of size {env_goal_dim}"
            )

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        achieved_goal = self._achieved_goal_spec(observation_spec)
        observation_spec.update(self._goal_specs(achieved_goal))
        return observation_spec

    def transform_input_spec(self, input_spec: Composite) -> Composite:
        # The goal entries are state (read back at reset for explicit goals); their shapes
        # come from the env's achieved-goal spec, which sits in the output spec.
        input_spec = input_spec.clone()
        achieved_goal = self._achieved_goal_spec(self.parent.full_observation_spec)
        input_spec["full_state_spec"].update(self._goal_specs(achieved_goal))
        return input_spec

    def transform_reward_spec(self, reward_spec: Composite) -> Composite:
        old = reward_spec.get(self.reward_key, None)
        if old is None:
            shape, device = reward_spec.shape + (1,), reward_spec.device
        else:
            shape, device = old.shape, old.device
        # Log-likelihoods can be positive and exp rewards are in (0, 1]: no common bound.
        reward_spec[self.reward_key] = Unbounded(shape=shape, dtype=torch.float32, device=device)
        return reward_spec
