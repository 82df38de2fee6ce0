"""GoalTransform: specs, rewards, goals held per episode, partial resets, explicit goals, seeds."""

from __future__ import annotations

import math
from typing import Any

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import Bounded, Categorical, Composite, OneHot, Unbounded
from torchrl.envs import EnvBase, TransformedEnv
from torchrl.envs.utils import check_env_specs, step_mdp

from agrl.modules import GoalTransform
from agrl.modules.goals.base import GoalModel

# Hand-made goal models with closed-form decoders, so the expected rewards are computable by
# hand and the tests do not depend on the trained models of agrl.modules.
LOC, SCALE = torch.tensor([1.0, 2.0]), torch.tensor([2.0, 4.0])
LOG_VAR = math.log(0.5)


class _HandMadeModel(GoalModel):
    """Normaliser fixed to ``(x - LOC) / SCALE``; decoder log-variance fixed to LOG_VAR."""

    kind = "test"

    def __init__(self, goal_dim: int = 2, code_dim: int = 2) -> None:
        super().__init__(goal_dim, code_dim)
        self.normalizer.loc.copy_(LOC[:goal_dim])
        self.normalizer.scale.copy_(SCALE[:goal_dim])

    @property
    def config(self) -> dict[str, Any]:
        return {}

    def _log_var_like(self, mean: torch.Tensor) -> torch.Tensor:
        return torch.full_like(mean, LOG_VAR)


class LatentModel(_HandMadeModel):
    """Continuous latent; decoder mean (normalised space) = the latent itself."""

    @property
    def code_spec(self) -> Unbounded:
        return Unbounded(shape=(self.code_dim,))

    def encode(self, goal_features):
        return self.normalize(goal_features)

    def decode_normalized(self, code):
        return code, self._log_var_like(code)

    def sample_prior(self, n, generator=None):
        return torch.randn(n, self.code_dim, generator=generator)


class OneHotModel(_HandMadeModel):
    """One-hot of 3 codes whose decoded means (normalised space) are CENTRES."""

    CENTRES = torch.tensor([[0.0, 0.0], [1.0, -1.0], [-2.0, 0.5]])

    def __init__(self) -> None:
        super().__init__(goal_dim=2, code_dim=3)

    @property
    def code_spec(self) -> OneHot:
        return OneHot(n=3, dtype=torch.float32)

    def encode(self, goal_features):
        distance = torch.cdist(self.normalize(goal_features), self.CENTRES)
        return torch.nn.functional.one_hot(distance.argmin(-1), 3).float()

    def decode_normalized(self, code):
        mean = code @ self.CENTRES
        return mean, self._log_var_like(mean)

    def sample_prior(self, n, generator=None):
        return torch.nn.functional.one_hot(torch.randint(3, (n,), generator=generator), 3).float()


class RawModel(_HandMadeModel):
    """Raw-goal baseline: the code is the target in goal-feature units."""

    @property
    def code_spec(self) -> Bounded:
        return Bounded(0.0, 10.0, shape=(2,))

    def encode(self, goal_features):
        return goal_features

    def decode_normalized(self, code):
        mean = self.normalize(code)
        return mean, self._log_var_like(mean)

    def sample_prior(self, n, generator=None):
        return 10 * torch.rand(n, 2, generator=generator)


class PointEnv(EnvBase):
    """Batched point mass: position += 0.5 * action; sub-env i ends after horizons[i] steps."""

    def __init__(self, horizons=(100, 100, 100, 100), goal_dim: int = 2) -> None:
        n = len(horizons)
        super().__init__(batch_size=[n])
        self.horizons = torch.tensor(horizons).unsqueeze(-1)
        self.position = torch.zeros(n, goal_dim)
        self.steps = torch.zeros(n, 1, dtype=torch.int64)
        self.observation_spec = Composite(
            observation=Unbounded(shape=(n, goal_dim)),
            achieved_goal=Unbounded(shape=(n, goal_dim)),
            shape=[n],
        )
        self.action_spec = Bounded(-1.0, 1.0, shape=(n, goal_dim))
        self.reward_spec = Unbounded(shape=(n, 1))
        self.full_done_spec = Composite(
            {key: Categorical(2, shape=(n, 1), dtype=torch.bool) for key in _DONE_KEYS},
            shape=[n],
        )

    def _observe(self, done: torch.Tensor) -> TensorDict:
        return TensorDict(
            observation=self.position.clone(),
            achieved_goal=self.position.clone(),
            done=done,
            terminated=torch.zeros_like(done),
            truncated=done.clone(),
            batch_size=self.batch_size,
        )

    def _reset(self, tensordict, **kwargs):
        mask = torch.ones(self.batch_size, dtype=torch.bool)
        if tensordict is not None and "_reset" in tensordict:
            mask = tensordict["_reset"].reshape(self.batch_size)
        self.position[mask] = 0.0
        self.steps[mask] = 0
        return self._observe(torch.zeros(*self.batch_size, 1, dtype=torch.bool))

    def _step(self, tensordict):
        self.position = self.position + 0.5 * tensordict["action"]
        self.steps += 1
        out = self._observe(self.steps >= self.horizons)
        out["reward"] = torch.zeros(*self.batch_size, 1)
        return out

    def _set_seed(self, seed):
        return seed


_DONE_KEYS = ("done", "terminated", "truncated")
MODELS = {"latent": LatentModel, "one_hot": OneHotModel, "raw": RawModel}


def goal_env(model=None, reward="mse", seed=0, **env_kwargs) -> TransformedEnv:
    model = LatentModel() if model is None else model
    return TransformedEnv(PointEnv(**env_kwargs), GoalTransform(model, reward, seed=seed))


@pytest.mark.parametrize("reward", ["mse", "log", "exp"])
@pytest.mark.parametrize("kind", list(MODELS))
def test_check_env_specs(kind, reward):
    env = goal_env(MODELS[kind](), reward)
    check_env_specs(env)
    assert isinstance(env.observation_spec["goal"], type(env.transform.goal_model.code_spec))
    assert env.observation_spec["goal"].shape == (4, env.transform.goal_model.code_dim)
    assert env.observation_spec["goal_state"].shape == (4, 2)
    assert env.state_spec["goal"].shape == (4, env.transform.goal_model.code_dim)
    assert env.reward_spec.shape == (4, 1)


def test_rewards_by_hand():
    achieved = torch.tensor([[3.0, 6.0]])  # normalised: (1, 1)
    latent = torch.tensor([[0.0, 1.0]])  # decodes to (0, 1) normalised, (1, 6) in features
    model = LatentModel()
    mse = GoalTransform(model, "mse").compute_reward(achieved, latent)
    assert mse.shape == (1, 1) and torch.allclose(mse, torch.tensor([[-1.0]]))
    log = GoalTransform(model, "log").compute_reward(achieved, latent)
    expected = -0.5 * (1.0 / 0.5 + 2 * LOG_VAR + 2 * math.log(2 * math.pi))
    assert torch.allclose(log, torch.tensor([[expected]]))
    exp = GoalTransform(model, "exp", sigma2=4.0).compute_reward(achieved, latent)
    assert torch.allclose(exp, torch.tensor([[math.exp(-2.0 / 4.0)]]))
    distance = GoalTransform(model, "distance").compute_reward(achieved, latent)
    assert torch.allclose(distance, torch.tensor([[-2.0]]))  # (3, 6) to (1, 6)
    far, near = torch.tensor([[3.0, 6.0]]), torch.tensor([[1.5, 6.0]])
    sparse = GoalTransform(model, "sparse", threshold=1.0).compute_reward(
        torch.cat([far, near]), latent.expand(2, 2)
    )
    assert torch.equal(sparse, torch.tensor([[-1.0], [0.0]]))  # 2 units away, 0.5 units
    one_hot = torch.eye(3)  # centres (0, 0), (1, -1), (-2, 0.5) in the normalised space
    mse = GoalTransform(OneHotModel(), "mse").compute_reward(achieved.expand(3, 2), one_hot)
    assert torch.allclose(mse, torch.tensor([[-2.0], [-4.0], [-9.25]]))
    raw = torch.tensor([[5.0, 2.0]])  # normalised (2, 0)
    mse = GoalTransform(RawModel(), "mse").compute_reward(achieved, raw)
    assert torch.allclose(mse, torch.tensor([[-2.0]]))


@pytest.mark.parametrize("reward", ["mse", "log", "exp", "distance"])
@pytest.mark.parametrize("kind", list(MODELS))
def test_step_reward_is_compute_reward_of_next_achieved_goal(kind, reward):
    env = goal_env(MODELS[kind](), reward)
    torch.manual_seed(0)
    td = env.rollout(4)
    transform = env.transform
    expected = transform.compute_reward(td["next", "achieved_goal"], td["goal"])
    assert td["next", "reward"].shape == (4, 4, 1)
    assert torch.allclose(td["next", "reward"], expected)
    assert not torch.allclose(td["next", "reward"][:, 0], td["next", "reward"][:, -1])
    decoded, _ = transform.goal_model.decode(td["goal"])
    assert torch.allclose(td["goal_state"], decoded, atol=1e-6)


def test_goal_held_for_the_episode_and_resampled_only_where_reset():
    env = goal_env(horizons=(2, 3, 5, 100))
    td = env.rollout(12, break_when_any_done=False)
    goal, next_goal = td["goal"], td["next", "goal"]
    assert torch.equal(next_goal, goal)  # carried into "next" on every step
    assert torch.equal(td["next", "goal_state"], td["goal_state"])
    done = td["next", "done"].squeeze(-1)
    changed = (goal[:, 1:] != goal[:, :-1]).any(-1)
    # A sub-env's goal changes exactly on the step after each of its episode ends.
    assert torch.equal(changed, done[:, :-1])
    assert done[:3].any(-1).all() and not done[3].any()


def test_explicit_goals_at_reset():
    env = goal_env()
    goal = torch.tensor([[0.5, -0.5], [1.0, 0.0], [0.0, 2.0], [-1.0, 1.0]])
    td = env.reset(TensorDict(goal=goal, batch_size=[4]))
    assert torch.equal(td["goal"], goal)
    assert torch.allclose(td["goal_state"], env.transform.goal_model.decode(goal)[0])
    target = torch.arange(8.0).reshape(4, 2)
    td = env.reset(TensorDict(goal=goal, goal_state=target, batch_size=[4]))
    assert torch.equal(td["goal_state"], target)
    # Partial reset with explicit goals for the reset sub-envs: the others keep theirs.
    td["action"] = torch.ones(4, 2)
    td = step_mdp(env.step(td))
    old = td["goal"].clone()
    mask = torch.tensor([True, False, True, False])
    request = td.clone()
    request["_reset"] = mask.unsqueeze(-1)
    request["goal"][mask] = -goal[mask]
    request["goal_state"][mask] = -target[mask]
    out = env.reset(request)
    assert torch.equal(out["goal"][mask], -goal[mask])
    assert torch.equal(out["goal_state"][mask], -target[mask])
    assert torch.equal(out["goal"][~mask], old[~mask])
    assert torch.equal(out["achieved_goal"][mask], torch.zeros(2, 2))
    assert torch.equal(out["achieved_goal"][~mask], torch.full((2, 2), 0.5))


def test_maybe_reset_samples_only_for_done_envs():
    env = goal_env()
    td = step_mdp(env.rand_step(env.reset()))
    old = td["goal"].clone()
    mask = torch.tensor([False, True, False, False])
    td["done"] = td["truncated"] = mask.unsqueeze(-1)
    out = env.maybe_reset(td)
    assert torch.equal(out["goal"][~mask], old[~mask])
    assert not torch.equal(out["goal"][mask], old[mask])


def test_seeded_goal_sampling_and_resume():
    def goals(env, resets=3):
        return torch.stack([env.reset()["goal"] for _ in range(resets)])

    assert torch.equal(goals(goal_env(seed=3)), goals(goal_env(seed=3)))
    assert not torch.equal(goals(goal_env(seed=3)), goals(goal_env(seed=4)))
    torch.manual_seed(7)
    first = goals(goal_env(seed=None))
    torch.manual_seed(7)
    assert torch.equal(first, goals(goal_env(seed=None)))
    env = goal_env(seed=3)
    env.reset()
    state = env.state_dict()
    expected = goals(env)
    resumed = goal_env(seed=99)
    resumed.load_state_dict(state)
    assert torch.equal(goals(resumed), expected)


def test_bad_inputs():
    with pytest.raises(ValueError, match="unknown reward 'l2'"):
        GoalTransform(LatentModel(), "l2")
    with pytest.raises(ValueError, match="sigma2"):
        GoalTransform(LatentModel(), "exp", sigma2=0.0)
    with pytest.raises(ValueError, match="threshold"):
        GoalTransform(LatentModel(), "sparse", threshold=0.0)
    env = TransformedEnv(PointEnv(goal_dim=3), GoalTransform(LatentModel(goal_dim=2)))
    with pytest.raises(ValueError, match="goal_dim=2 .* 'achieved_goal' of size 3"):
        env.reset()
    with pytest.raises(ValueError, match="goal_dim=2"):
        _ = env.observation_spec
    env = goal_env()
    td = env.reset().exclude("goal")
    td["action"] = torch.zeros(4, 2)
    with pytest.raises(KeyError, match="'goal' is missing"):
        env.step(td)


def _diffdrive():
    from agrl.envs import DiffDriveEnv

    return DiffDriveEnv(num_envs=4)


def _arm():
    from agrl.envs.batched_arm_env import BatchedArmEnv

    return BatchedArmEnv(num_envs=4)


@pytest.mark.parametrize("make_env", [_diffdrive, _arm], ids=["diffdrive", "arm"])
def test_with_agrl_goal_models_on_agrl_envs(make_env):
    from agrl.modules import VQVAE, GaussianVAE, IdentityGoalModel

    goal_dim = make_env().observation_spec["achieved_goal"].shape[-1]
    goals = torch.rand(16, goal_dim)
    models = [
        GaussianVAE(goal_dim, hidden_sizes=[16]),
        VQVAE(goal_dim, hidden_sizes=[16]),
        IdentityGoalModel(goal_dim),
    ]
    for model in models:
        model.fit_statistics(goals)
        for reward in ("mse", "log"):
            env = TransformedEnv(make_env(), GoalTransform(model, reward, seed=0))
            check_env_specs(env)
            td = env.rollout(3)
            assert torch.equal(td["goal"], td["goal"][:, :1].expand_as(td["goal"]))
            expected = env.transform.compute_reward(td["next", "achieved_goal"], td["goal"])
            assert torch.allclose(td["next", "reward"], expected)


def test_posterior_goals_are_codes_of_the_given_states():
    from agrl.modules import IdentityGoalModel, PosteriorGoals

    states = torch.tensor([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]])
    model = IdentityGoalModel(2, low=[0.0, 0.0], high=[10.0, 10.0])
    transform = GoalTransform(model, "mse", seed=0, sampler=PosteriorGoals(model, states))
    assert transform.sampling == "posterior"
    goals = transform.sample_goals(300)  # the identity's posterior: the state itself
    assert (goals[:, None] == states[None]).all(-1).any(-1).all()
    assert len(torch.unique(goals, dim=0)) == 3  # each state is drawn
    env = TransformedEnv(PointEnv(), transform)
    td = env.reset()
    assert (td["goal_state"][:, None] == states[None]).all(-1).any(-1).all()
    assert GoalTransform(model, "mse").sampling == "prior"
    with pytest.raises(ValueError):
        PosteriorGoals(model, torch.zeros(0, 2))


def test_a_vae_posterior_goal_is_drawn_near_the_state_s_encoding():
    from agrl.modules import GaussianVAE

    torch.manual_seed(0)
    model = GaussianVAE(2, latent_dim=2)
    states = torch.tensor([[1.0, 2.0]]).expand(2000, 2)
    draws = model.sample_posterior(states, torch.Generator().manual_seed(0))
    loc, log_var = model.posterior(states[:1])
    assert torch.allclose(draws.mean(0), loc[0], atol=0.1)
    assert torch.allclose(draws.var(0).log(), log_var[0], atol=0.15)
    again = model.sample_posterior(states, torch.Generator().manual_seed(0))
    assert torch.equal(draws, again)
