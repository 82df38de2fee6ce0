"""TD3Update: learning on a fixed batch, policy delay, metrics, checkpoints, inputs."""

from __future__ import annotations

import io

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import Bounded

from agrl.modules import TD3Update, make_td3_actor_critic

SPEC = Bounded(-1.0, 1.0, shape=(2,))


def replay_batch(n: int = 64, seed: int = 0) -> TensorDict:
    gen = torch.Generator().manual_seed(seed)

    def step():
        return {
            "observation": torch.randn(n, 4, generator=gen),
            "goal": torch.randn(n, 2, generator=gen),
        }

    return TensorDict(
        {
            **step(),
            "action": torch.rand(n, 2, generator=gen) * 2 - 1,
            "goal_state": torch.randn(n, 2, generator=gen),  # extra entries are ignored
            "next": {
                **step(),
                "reward": torch.randn(n, 1, generator=gen),
                "done": torch.zeros(n, 1, dtype=torch.bool),
                "terminated": torch.zeros(n, 1, dtype=torch.bool),
            },
        },
        batch_size=[n],
    )


def make_update(policy_delay: int = 2, spec=SPEC, **kwargs) -> TD3Update:
    torch.manual_seed(0)
    actor, critic = make_td3_actor_critic(4, 2, spec, actor_hidden=(16,), critic_hidden=(32, 32))
    return TD3Update(actor, critic, spec, policy_delay=policy_delay, **kwargs)


def flat(params) -> torch.Tensor:
    return torch.cat([p.detach().flatten() for p in params.values(True, True)]).clone()


def test_critic_loss_decreases_on_a_fixed_batch():
    update = make_update(gamma=0.5)
    batch = replay_batch()
    losses = torch.stack([update(batch)["loss_qvalue"] for _ in range(150)])
    assert losses[-10:].mean() < 0.5 * losses[:10].mean()


@pytest.mark.parametrize("deactivate_vmap", [True, False])
def test_actor_and_targets_move_only_every_policy_delay_calls(deactivate_vmap):
    update = make_update(policy_delay=3, deactivate_vmap=deactivate_vmap)
    loss = update.loss
    actor_module_params = list(loss.actor_network.parameters())
    batch = replay_batch()
    for call in range(1, 7):
        actor, target_actor = (
            flat(loss.actor_network_params),
            flat(loss.target_actor_network_params),
        )
        critic, target_critic = (
            flat(loss.qvalue_network_params),
            flat(loss.target_qvalue_network_params),
        )
        metrics = update(batch)
        delayed = call % 3 == 0
        assert ("loss_actor" in metrics) == delayed
        assert not torch.equal(flat(loss.qvalue_network_params), critic)
        for before, params in (
            (actor, loss.actor_network_params),
            (target_actor, loss.target_actor_network_params),
            (target_critic, loss.target_qvalue_network_params),
        ):
            assert torch.equal(flat(params), before) != delayed
    # The actor module itself is trained (collectors and exploration policies hold it).
    assert all(
        p is q for p, q in zip(actor_module_params, loss.actor_network_params.values(True, True))
    )


@pytest.mark.parametrize("deactivate_vmap", [True, False])
def test_actor_loss_equals_td3loss_and_trains_the_actor_only(deactivate_vmap):
    actor, critic = make_td3_actor_critic(4, 2, SPEC)
    update = TD3Update(actor, critic, SPEC, deactivate_vmap=deactivate_vmap)
    batch = replay_batch()
    reference, _ = update.loss.actor_loss(batch)
    ours = update.actor_loss(batch)
    torch.testing.assert_close(ours, reference)
    ours.backward()
    assert all(p.grad is not None for p in update.loss.actor_network_params.values(True, True))
    assert all(p.grad is None for p in update.loss.qvalue_network_params.values(True, True))


def test_critic_step_trains_the_critics_only_and_the_actor_loss_follows_them():
    update = make_update()
    loss = update.loss
    batch = replay_batch()
    actor, critic = flat(loss.actor_network_params), flat(loss.qvalue_network_params)
    for _ in range(3):
        loss_qvalue, q_value = update.critic_step(batch)
    assert loss_qvalue.shape == q_value.shape == () and not loss_qvalue.requires_grad
    assert update.num_updates == 0  # the policy delay counts whole updates only
    assert torch.equal(flat(loss.actor_network_params), actor)
    assert not torch.equal(flat(loss.qvalue_network_params), critic)
    # The actor loss reads the critic as trained now, not as it was when the update was built.
    torch.testing.assert_close(update.actor_loss(batch), loss.actor_loss(batch)[0])


def test_metrics_are_detached_scalars():
    update = make_update(policy_delay=1)
    metrics = update(replay_batch())
    assert set(metrics.keys()) == {"loss_qvalue", "q_value", "loss_actor"}
    assert all(v.shape == () and not v.requires_grad for v in metrics.values())


def test_state_dict_resumes_identically():
    batch = replay_batch()
    update = make_update()
    for _ in range(3):
        update(batch)
    checkpoint = io.BytesIO()  # a real round trip: in memory, optimisers would share tensors
    torch.save(update.state_dict(), checkpoint)
    checkpoint.seek(0)
    resumed = make_update()
    resumed.load_state_dict(torch.load(checkpoint))
    assert resumed.num_updates == 3
    torch.manual_seed(1)
    expected = [update(batch) for _ in range(2)]
    torch.manual_seed(1)
    got = [resumed(batch) for _ in range(2)]
    for a, b in zip(expected, got):
        assert torch.equal(a["loss_qvalue"], b["loss_qvalue"])
    assert torch.equal(
        flat(update.loss.actor_network_params), flat(resumed.loss.actor_network_params)
    )


def test_batched_env_action_spec_and_bad_policy_delay():
    update = make_update(spec=Bounded(-1.0, 1.0, shape=(8, 2)))
    update(replay_batch(n=64))  # batch size differs from the number of envs
    with pytest.raises(ValueError, match="policy_delay"):
        make_update(policy_delay=0)


@pytest.mark.parametrize("loss_function", ["l1", "smooth_l1"])
def test_critic_regression_loss_is_configurable(loss_function):
    update = make_update(gamma=0.5, loss_function=loss_function)
    assert update.loss.loss_function == loss_function
    batch = replay_batch()
    losses = torch.stack([update(batch)["loss_qvalue"] for _ in range(150)])
    assert losses[-10:].mean() < 0.6 * losses[:10].mean()  # l1 falls slowest: 1.82 -> 0.92
    with pytest.raises(ValueError, match=r"loss_function must be one of .*'huber'"):
        make_update(loss_function="huber")


def test_a_critic_reads_entries_the_actor_does_not_at_both_ends_of_a_step():
    torch.manual_seed(0)
    actor, critic = make_td3_actor_critic(
        4, 2, SPEC, actor_hidden=(16,), critic_hidden=(32, 32), critic_features_dim=3
    )
    assert "geodesic_features" in critic.in_keys and "geodesic_features" not in actor.in_keys
    update = TD3Update(actor, critic, SPEC, policy_noise=0.0)
    batch = replay_batch()
    gen = torch.Generator().manual_seed(1)
    batch["geodesic_features"] = torch.randn(64, 3, generator=gen)
    batch["next", "geodesic_features"] = torch.randn(64, 3, generator=gen)
    loss, _ = update.loss.value_loss(batch.clone())
    # the TD target reads the next state's features: other ones change the critic loss
    other = batch.clone()
    other["next", "geodesic_features"] = torch.randn(64, 3, generator=gen)
    assert not torch.allclose(update.loss.value_loss(other)[0], loss)
    # the actor's loss reads the current ones, and the actor alone still acts without them
    assert torch.isfinite(update.actor_loss(batch))
    plain = batch.exclude("geodesic_features", ("next", "geodesic_features"))
    assert actor(plain.clone())["action"].shape == (64, 2)
    with pytest.raises(KeyError):
        update.loss.value_loss(plain)


def test_the_greedy_actor_term_pulls_the_actor_to_the_critics_best_sampled_action():
    update = make_update(greedy_weight=0.5, greedy_candidates=16, greedy_states=32)
    loss = update.loss
    batch = replay_batch()
    torch.manual_seed(3)
    ours = update.actor_loss(batch)
    # the same candidates again: the first critic's best of them and of the actor's own action
    torch.manual_seed(3)
    states = loss.actor_network(batch.select(*loss.actor_network.in_keys))[:32]
    action = states["action"].detach()
    candidates = torch.cat((action[:, None], torch.rand(32, 16, 2) * 2 - 1), 1)
    scored = states.select("observation", "goal").unsqueeze(1).expand(32, 17).reshape(-1)
    scored["action"] = candidates.reshape(-1, 2)
    with update._first_critic_params.to_module(loss.qvalue_network):
        values = loss.qvalue_network(scored)["state_action_value"].view(32, 17).detach()
    best = values.argmax(1)
    assert (values[torch.arange(32), best] >= values[:, 0]).all()
    gap = (action - candidates[torch.arange(32), best]).pow(2).sum(-1).mean()
    torch.testing.assert_close(ours, loss.actor_loss(batch)[0] + 0.5 * gap)
    ours.backward()  # the term trains the actor only
    assert all(p.grad is None for p in loss.qvalue_network_params.values(True, True))
    with pytest.raises(ValueError, match="greedy_weight must be >= 0"):
        make_update(greedy_weight=-1.0)


def test_the_greedy_term_on_visited_states_adds_to_the_loss_and_is_drawn_on_actor_steps():
    update = make_update(visited_greedy_weight=2.0, greedy_candidates=16, greedy_states=32)
    loss = update.loss
    batch, visited = replay_batch(), replay_batch()[32:]
    visited["observation"] = visited["observation"] + 3.0  # states the batch does not have
    torch.manual_seed(3)
    ours = update.actor_loss(batch, visited)
    torch.manual_seed(3)  # the same candidates: the term is the greedy gap on those states
    with update._first_critic_params.to_module(loss.qvalue_network):
        gap = update._greedy_gap(loss.actor_network(visited.select(*loss.actor_network.in_keys)))
    torch.testing.assert_close(ours, update.actor_loss(batch) + 2.0 * gap)
    assert gap > 0
    drawn = []
    for _ in range(4):  # two critic-only calls, two actor steps
        update(batch, lambda: drawn.append(1) or visited)
    assert len(drawn) == 2
    with pytest.raises(ValueError, match="visited_greedy_weight must be >= 0"):
        make_update(visited_greedy_weight=-1.0)


def test_the_averaged_actor_is_a_moving_average_of_the_actor_after_each_actor_step():
    batch = replay_batch()
    plain = make_update()
    assert plain.averaged_actor is plain.actor  # no average: the actor itself
    update = make_update(actor_average=0.75)
    actor, averaged = update.actor, update.averaged_actor
    expected = None
    for call in range(1, 7):
        update(batch)
        if call % 2 == 0:  # an actor step: the average takes a quarter of the new weights
            weights = torch.cat([p.detach().flatten() for p in actor.parameters()])
            expected = weights if expected is None else 0.75 * expected + 0.25 * weights
    got = torch.cat([p.flatten() for p in averaged.parameters()])
    assert torch.allclose(got, expected) and not torch.allclose(got, weights)
    assert not any(p.requires_grad for p in averaged.parameters())
    assert averaged(batch.clone())["action"].shape == batch["action"].shape

    checkpoint = io.BytesIO()
    torch.save(update.state_dict(), checkpoint)
    checkpoint.seek(0)
    resumed = make_update(actor_average=0.75)
    resumed.load_state_dict(torch.load(checkpoint))
    for continued in (update, resumed):
        torch.manual_seed(1)  # the same target-policy noise
        continued(batch), continued(batch)
    assert torch.equal(
        torch.cat([p.flatten() for p in update.averaged_actor.parameters()]),
        torch.cat([p.flatten() for p in resumed.averaged_actor.parameters()]),
    )
    with pytest.raises(ValueError, match="actor_average must be in"):
        make_update(actor_average=1.0)


def test_the_actor_rate_falls_linearly_to_its_end_over_its_steps_and_resumes():
    batch = replay_batch()
    update = make_update(actor_lr=1e-3, actor_lr_end=2e-4, actor_lr_steps=4)
    rates = []
    for _ in range(12):  # six actor steps: four of annealing, then the end rate held
        update(batch)
        rates.append(update.actor_optimizer.param_groups[0]["lr"])
    assert rates[::2] == pytest.approx([1e-3, 8e-4, 6e-4, 4e-4, 2e-4, 2e-4])
    assert update.critic_optimizer.param_groups[0]["lr"] == 1e-3  # the critics' rate stays

    checkpoint = io.BytesIO()
    torch.save(update.state_dict(), checkpoint)
    checkpoint.seek(0)
    resumed = make_update(actor_lr=1e-3, actor_lr_end=2e-4, actor_lr_steps=4)
    resumed.load_state_dict(torch.load(checkpoint))
    resumed(batch), resumed(batch)
    assert resumed.actor_optimizer.param_groups[0]["lr"] == pytest.approx(2e-4)
    with pytest.raises(ValueError, match="actor_lr_end must be in"):
        make_update(actor_lr=1e-3, actor_lr_end=2e-3)
