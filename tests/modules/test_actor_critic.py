"""TD3 actor/critic builders and the exploration policy: keys, shapes, bounds, noise."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictSequential
from torchrl.data import Bounded, Composite, Unbounded
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import MLP

from agrl.modules import make_exploration_policy, make_td3_actor_critic

UNIT = Bounded(-1.0, 1.0, shape=(2,))


def inputs(n: int = 16, code_dim: int = 3) -> TensorDict:
    return TensorDict(
        observation=10 * torch.randn(n, 4), goal=torch.randn(n, code_dim), batch_size=[n]
    )


def test_keys_shapes_and_sizes():
    actor, critic = make_td3_actor_critic(4, 3, UNIT, actor_hidden=(8, 8), critic_hidden=(16,))
    assert actor.in_keys == ["observation", "goal"] and actor.out_keys == ["action"]
    assert critic.in_keys == ["observation", "goal", "action"]
    assert critic.out_keys == ["state_action_value"]
    td = critic(actor(inputs()))
    assert td["action"].shape == (16, 2) and td["state_action_value"].shape == (16, 1)
    assert td["action"].abs().max() < 1
    widths = [layer.out_features for layer in critic.module if isinstance(layer, torch.nn.Linear)]
    assert widths == [16, 1]
    assert isinstance(actor.module, MLP) and isinstance(actor.module[-1], torch.nn.Tanh)


def test_batched_and_composite_specs_and_other_bounds():
    batched = Composite(action=Bounded(0.0, 4.0, shape=(5, 2)), shape=[5])
    actor, _ = make_td3_actor_critic(4, 3, batched)
    assert isinstance(actor, TensorDictSequential)  # TanhModule rescales to the box
    action = actor(inputs(n=64))["action"]
    assert action.shape == (64, 2) and (action > 0).all() and (action < 4).all()
    actor, _ = make_td3_actor_critic(4, 3, Bounded(-1.0, 1.0, shape=(5, 2)))
    assert actor(inputs(n=7))["action"].shape == (7, 2)


def test_unbounded_action_spec_is_rejected():
    with pytest.raises(ValueError, match="must be Bounded"):
        make_td3_actor_critic(4, 3, Unbounded(shape=(2,)))


def test_exploration_noise_bounds_and_annealing():
    torch.manual_seed(0)
    actor, _ = make_td3_actor_critic(4, 3, UNIT)
    policy = make_exploration_policy(actor, UNIT, 0.5, sigma_end=0.1, annealing_num_steps=4)
    td = inputs(n=256)
    clean = actor(td.clone())["action"]
    noisy = policy(td.clone())["action"]
    assert noisy.abs().max() <= 1 and (noisy - clean).abs().mean() > 0.1
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        assert torch.equal(policy(td.clone())["action"], clean)
    policy[-1].step(2)
    assert float(policy[-1].sigma) == pytest.approx(0.3)
    policy[-1].step(10)
    assert float(policy[-1].sigma) == pytest.approx(0.1)
    constant = make_exploration_policy(actor, UNIT, 0.2)
    constant[-1].step(100)
    assert float(constant[-1].sigma) == pytest.approx(0.2)
    assert policy[0] is actor  # the policy sees every update of the actor
