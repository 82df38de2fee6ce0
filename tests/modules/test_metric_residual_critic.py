"""The MRN critic: a quasimetric by construction, a critic TD3Loss trains; the MLP critic's
LayerNorm option."""

import pytest
import torch
from torch import nn

from agrl.modules import MetricResidualCritic, TD3Update, make_td3_actor_critic
from tests.modules.test_td3_update import SPEC, replay_batch


def test_the_distance_is_a_quasimetric():
    torch.manual_seed(0)
    critic = MetricResidualCritic(4, 2, 2, hidden=(32,), embedding_dim=8)
    x, y, w = torch.randn(3, 256, 8).unbind(0)
    with torch.no_grad():
        assert critic.distance(x, x).max() < 1e-3  # zero to itself (up to the norm's epsilon)
        assert (critic.distance(x, y) >= 0).all()
        # the triangle inequality, which a plain MLP critic can only learn from data
        assert (critic.distance(x, y) <= critic.distance(x, w) + critic.distance(w, y) + 1e-4).all()
        assert not torch.allclose(critic.distance(x, y), critic.distance(y, x))  # asymmetric


def test_td3_learns_with_the_mrn_critic_and_its_offset_fits_positive_values():
    torch.manual_seed(0)
    actor, critic = make_td3_actor_critic(
        4, 2, SPEC, actor_hidden=(16,), critic_hidden=(32, 32), critic="mrn", critic_embedding=8
    )
    assert isinstance(critic.module, MetricResidualCritic)
    # Adam moves the offset by about the learning rate per step: a fast one for a short test
    update = TD3Update(actor, critic, SPEC, gamma=0.5, critic_lr=1e-2)
    batch = replay_batch()
    batch["next", "reward"] = batch["next", "reward"].abs() + 1.0  # Q = r / (1 - gamma) > 2
    losses = torch.stack([update(batch)["loss_qvalue"] for _ in range(200)])
    assert losses[-10:].mean() < 0.2 * losses[:10].mean()
    offsets = [v for k, v in update.loss.qvalue_network_params.items(True, True) if "offset" in k]
    assert offsets and all((offset > 1.0).all() for offset in offsets)


def test_the_mlp_critic_can_normalise_its_hidden_layers():
    _, critic = make_td3_actor_critic(4, 2, SPEC, critic_hidden=(32, 16), critic_layer_norm=True)
    norms = [m.normalized_shape for m in critic.modules() if isinstance(m, nn.LayerNorm)]
    assert norms == [(32,), (16,)]
    _, plain = make_td3_actor_critic(4, 2, SPEC)
    assert not any(isinstance(m, nn.LayerNorm) for m in plain.modules())


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"critic": "bilinear"}, "critic='bilinear'"),
        ({"critic": "mrn", "critic_layer_norm": True}, "not to critic='mrn'"),
        ({"critic": "mrn", "critic_embedding": 0}, "embedding_dim must be >= 1"),
    ],
)
def test_bad_critic_settings_are_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        make_td3_actor_critic(4, 2, SPEC, **kwargs)
