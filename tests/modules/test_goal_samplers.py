"""Goal samplers: the prior, the posterior of explored states and a mixture prior fitted to it."""

import pytest
import torch

from agrl.modules import (
    VQVAE,
    GaussianVAE,
    IdentityGoalModel,
    MixturePrior,
    PosteriorGoals,
    PriorGoals,
    make_goal_sampler,
)


@pytest.fixture
def vae_and_states():
    torch.manual_seed(0)
    model = GaussianVAE(2, latent_dim=2)
    # Two clusters of explored states: the aggregate posterior has two modes.
    states = torch.cat((torch.randn(300, 2) * 0.05 + 0.2, torch.randn(300, 2) * 0.05 + 0.8))
    model.fit_statistics(states)
    return model, states


def test_a_mixture_prior_matches_the_encodings_of_the_states(vae_and_states):
    model, states = vae_and_states
    generator = torch.Generator().manual_seed(1)
    with torch.no_grad():
        encodings = model.encode(states)
        learned = MixturePrior(model, states, n_components=8, seed=0).sample(20_000, generator)
        prior = PriorGoals(model).sample(20_000, generator)
    assert torch.allclose(learned.mean(0), encodings.mean(0), atol=0.02)
    assert torch.allclose(learned.std(0), encodings.std(0), rtol=0.1)
    # ... and not the N(0, I) prior, which ignores the data.
    assert (learned.std(0) - prior.std(0)).abs().max() > 0.5


def test_a_mixture_prior_is_reproducible(vae_and_states):
    model, states = vae_and_states
    draws = [
        MixturePrior(model, states, n_components=4, seed=3).sample(
            50, torch.Generator().manual_seed(0)
        )
        for _ in range(2)
    ]
    assert torch.equal(*draws)


def test_samplers_by_name_and_their_refusals(vae_and_states):
    model, states = vae_and_states
    assert isinstance(make_goal_sampler("prior", model), PriorGoals)
    assert isinstance(make_goal_sampler("posterior", model, states), PosteriorGoals)
    assert make_goal_sampler("learned_prior", model, states).name == "learned_prior"
    with pytest.raises(ValueError, match="unknown goal sampler"):
        make_goal_sampler("uniform", model, states)
    with pytest.raises(ValueError, match="needs the explored goal features"):
        make_goal_sampler("posterior", model)
    for discrete in (VQVAE(2, num_codes=4), IdentityGoalModel(2, low=[0, 0], high=[1, 1])):
        with pytest.raises(ValueError, match="mixture prior"):
            MixturePrior(discrete, states)
