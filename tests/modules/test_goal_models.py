"""Goal models: shapes, TensorDict keys, the shared interface, and input validation."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import set_interaction_type
from torchrl.data import Bounded, OneHot, Unbounded

from agrl.modules import (
    VQVAE,
    GaussianVAE,
    IdentityGoalModel,
    Standardizer,
    VAELoss,
    VQVAELoss,
)
from agrl.modules.goals.gaussian_mlp import GaussianMLP, soft_clamp

GOALS = torch.tensor([[100.0, 200.0], [300.0, 50.0], [550.0, 500.0], [20.0, 580.0]])


def fitted(model):
    model.fit_statistics(GOALS)
    return model


def all_models():
    return [
        fitted(GaussianVAE(2, latent_dim=3, hidden_sizes=[16, 8])),
        fitted(VQVAE(2, num_codes=5, embedding_dim=4, hidden_sizes=[16])),
        fitted(IdentityGoalModel(2)),
    ]


@pytest.mark.parametrize("model", all_models(), ids=lambda m: m.kind)
def test_interface_shapes_and_specs(model):
    gen = torch.Generator().manual_seed(0)
    codes = model.sample_prior(7, gen)
    assert codes.shape == (7, model.code_dim)
    assert model.code_spec.shape == (model.code_dim,)
    assert model.code_spec.is_in(codes[0])
    batch = GOALS.expand(3, 4, 2)
    code = model.encode(batch)
    assert code.shape == (3, 4, model.code_dim)
    mean, log_var = model.decode(code)
    assert mean.shape == log_var.shape == (3, 4, 2)
    assert model.log_prob(batch, code).shape == (3, 4)
    assert torch.allclose(model.denormalize(model.normalize(GOALS)), GOALS, atol=1e-4)


def test_spec_kinds_and_priors():
    vae, vq, identity = all_models()
    assert isinstance(vae.code_spec, Unbounded)
    assert isinstance(vq.code_spec, OneHot)
    assert isinstance(identity.code_spec, Bounded)
    gen = torch.Generator().manual_seed(0)
    z = vae.sample_prior(20_000, gen)
    assert abs(float(z.mean())) < 0.03 and abs(float(z.std()) - 1) < 0.03
    one_hot = vq.sample_prior(5000, gen)
    assert torch.equal(one_hot.sum(-1), torch.ones(5000))
    assert (one_hot.mean(0) - 0.2).abs().max() < 0.03  # uniform over the 5 codes
    box = identity.sample_prior(5000, gen)
    assert torch.equal(identity.low, GOALS.min(0).values)
    assert torch.equal(identity.high, GOALS.max(0).values)
    assert bool(((box >= identity.low) & (box <= identity.high)).all())


@pytest.mark.parametrize("model", all_models(), ids=lambda m: m.kind)
def test_sample_prior_follows_the_generator(model):
    a = model.sample_prior(6, torch.Generator().manual_seed(3))
    b = model.sample_prior(6, torch.Generator().manual_seed(3))
    c = model.sample_prior(6, torch.Generator().manual_seed(4))
    assert torch.equal(a, b) and not torch.equal(a, c)


def test_vae_tensordict_modules_and_keys():
    vae = fitted(GaussianVAE(2, latent_dim=3, hidden_sizes=[16]))
    assert vae.encoder.in_keys == ["goal_normalized"]
    assert vae.encoder.out_keys == ["z_loc", "z_log_var"]
    assert vae.sampler.out_keys == ["z"]
    assert vae.decoder.in_keys == ["z"]
    assert vae.decoder.out_keys == ["recon_loc", "recon_log_var"]
    td = vae(TensorDict(achieved_goal=GOALS, batch_size=[4]))
    for key, dim in [("goal_normalized", 2), ("z_loc", 3), ("z_log_var", 3), ("z", 3)]:
        assert td[key].shape == (4, dim)
    assert td["recon_loc"].shape == td["recon_log_var"].shape == (4, 2)
    assert torch.allclose(td["goal_normalized"], vae.normalize(GOALS))
    assert torch.allclose(td["z_loc"], vae.encode(GOALS))
    assert not torch.equal(td["z"], td["z_loc"])  # sampled by default
    with set_interaction_type("mode"):
        td = vae(TensorDict(achieved_goal=GOALS, batch_size=[4]))
    assert torch.equal(td["z"], td["z_loc"])
    mean, log_var = vae.decode_normalized(td["z"])
    assert torch.allclose(td["recon_loc"], mean) and torch.allclose(td["recon_log_var"], log_var)


def test_vqvae_tensordict_modules_and_codes():
    vq = fitted(VQVAE(2, num_codes=5, embedding_dim=4, hidden_sizes=[16]))
    td = vq(TensorDict(achieved_goal=GOALS, batch_size=[4]))
    assert td["z_e"].shape == td["z_q"].shape == (4, 4)
    assert torch.equal(td["code"], vq.encode(GOALS))
    assert torch.equal(td["code"].sum(-1), torch.ones(4))
    assert torch.allclose(td["z_q"], vq.codebook[vq.code_index(GOALS)])  # snapped to codes
    mean, _ = vq.decode_normalized(td["code"])
    assert torch.allclose(td["recon_loc"], mean, atol=1e-6)


def test_straight_through_gradient_reaches_the_encoder():
    vq = fitted(VQVAE(2, num_codes=5, embedding_dim=4, hidden_sizes=[16]))
    terms = VQVAELoss(vq)(TensorDict(achieved_goal=GOALS, batch_size=[4]))
    terms["loss_reconstruction"].backward()
    encoder_grads = [p.grad for p in vq.encoder.parameters()]
    assert all(g is not None and g.abs().sum() > 0 for g in encoder_grads)
    assert vq.codebook.grad is None or vq.codebook.grad.abs().sum() == 0


def test_decode_and_log_prob_units():
    vae = fitted(GaussianVAE(2, latent_dim=2, hidden_sizes=[8]))
    z = torch.randn(5, 2)
    mean_n, log_var_n = vae.decode_normalized(z)
    mean, log_var = vae.decode(z)
    scale = vae.normalizer.scale
    assert torch.allclose(mean, mean_n * scale + vae.normalizer.loc)
    assert torch.allclose(log_var, log_var_n + 2 * torch.log(scale))
    normal = torch.distributions.Normal(mean_n, torch.exp(0.5 * log_var_n))
    expected = normal.log_prob(vae.normalize(GOALS[:1])).sum(-1)
    assert torch.allclose(vae.log_prob(GOALS[:1], z), expected, atol=1e-5)


def test_identity_model_is_the_identity():
    model = IdentityGoalModel(2, low=[0.0, 0.0], high=[600.0, 600.0], log_var=-1.0)
    model.fit_statistics(GOALS)
    assert torch.equal(model.encode(GOALS), GOALS)
    mean, log_var = model.decode(GOALS)
    assert torch.allclose(mean, GOALS, atol=1e-4)
    assert torch.allclose(model.decode_normalized(GOALS)[1], torch.full((4, 2), -1.0))
    assert torch.equal(model.low, torch.zeros(2))  # a given box is kept, not refitted
    assert not list(model.parameters())


def test_decoder_log_variance_soft_clamp():
    net = GaussianMLP(2, 2, [8], "relu", log_var_clamp=(-2.0, 2.0))
    with torch.no_grad():
        _, log_var = net(torch.randn(100, 2) * 1e4)
    assert bool((log_var >= -2).all() and (log_var <= 2).all())
    assert float(log_var.max() - log_var.min()) > 3  # saturates at both ends, not inside
    x = torch.linspace(-0.5, 0.5, 11)
    assert torch.allclose(soft_clamp(x, -2.0, 2.0), x, atol=0.02)  # ~identity mid-range


def test_standardizer_fit_and_constant_dimension():
    norm = Standardizer(3)
    data = torch.tensor([[0.0, 5.0, 7.0], [2.0, 15.0, 7.0]])
    norm.fit(data)
    assert torch.allclose(norm.loc, torch.tensor([1.0, 10.0, 7.0]))
    assert torch.allclose(norm.scale, torch.tensor([1.0, 5.0, 1.0]))  # constant dim: scale 1
    assert bool(norm.fitted)
    disabled = Standardizer(3, enabled=False)
    disabled.fit(data)
    assert torch.equal(disabled.normalize(data), data)


def test_losses_return_named_terms():
    vae = fitted(GaussianVAE(2, hidden_sizes=[8]))
    td = TensorDict(achieved_goal=GOALS, batch_size=[4])
    terms = VAELoss(vae, beta=2.0)(td)
    assert set(terms.keys()) == {"loss_reconstruction", "loss_kl", "kl"}
    assert torch.allclose(terms["loss_kl"], 2.0 * terms["kl"])
    loss = VAELoss(vae, reconstruction="mse", reduction="mean")
    loss.set_keys(goal="target")
    out = loss(TensorDict(target=GOALS, batch_size=[4]))
    assert out["loss_reconstruction"].ndim == 0 and loss.in_keys == ["target"]
    vq_terms = VQVAELoss(fitted(VQVAE(2, hidden_sizes=[8])))(td)
    assert set(vq_terms.keys()) == {
        "loss_reconstruction",
        "loss_codebook",
        "loss_commitment",
        "perplexity",
    }
    assert 1 <= float(vq_terms["perplexity"]) <= 10


def test_kl_matches_torch_distributions():
    vae = fitted(GaussianVAE(2, latent_dim=3, hidden_sizes=[8]))
    loc, log_var = vae.posterior(GOALS)
    q = torch.distributions.Normal(loc, torch.exp(0.5 * log_var))
    p = torch.distributions.Normal(torch.zeros_like(loc), torch.ones_like(loc))
    expected = torch.distributions.kl_divergence(q, p).sum(-1)
    assert torch.allclose(vae.kl_to_prior(GOALS), expected, atol=1e-5)


@pytest.mark.parametrize("model", all_models(), ids=lambda m: m.kind)
def test_wrong_dimension_is_a_clear_error(model):
    with pytest.raises(ValueError, match=r"goal_features must have shape \[\.\.\., 2\]"):
        model.encode(torch.zeros(4, 3))
    with pytest.raises(ValueError, match=r"code must have shape"):
        model.decode(torch.zeros(4, model.code_dim + 1))
    with pytest.raises(ValueError, match="must be a torch.Tensor"):
        model.encode([[1.0, 2.0]])


@pytest.mark.parametrize(
    ("build", "message"),
    [
        (lambda: GaussianVAE(0), "goal_dim must be a positive integer"),
        (lambda: GaussianVAE(2, latent_dim=1.5), "latent_dim must be a positive integer"),
        (lambda: GaussianVAE(2, hidden_sizes=[]), "hidden_sizes must be a non-empty list"),
        (lambda: GaussianVAE(2, activation="sigmoidish"), "activation must be one of"),
        (lambda: GaussianVAE(2, decoder_log_var_clamp=(2, -2)), "low < high"),
        (lambda: VQVAE(2, embedding_dim=0), "embedding_dim must be a positive integer"),
        (lambda: IdentityGoalModel(2, low=[0.0, 0.0]), "give both low and high"),
        (lambda: IdentityGoalModel(2, low=[0.0], high=[1.0]), "low must be 2 finite numbers"),
        (lambda: IdentityGoalModel(2, low=[1.0, 1.0], high=[0.0, 2.0]), "low <= high"),
        (lambda: VAELoss(GaussianVAE(2), beta=-1.0), "beta must be >= 0"),
        (lambda: VAELoss(GaussianVAE(2), reconstruction="l1"), "reconstruction must be one of"),
        (lambda: VAELoss(GaussianVAE(2), reduction="max"), "reduction must be one of"),
        (lambda: VAELoss(VQVAE(2)), "VAELoss needs a GaussianVAE"),
        (lambda: VQVAELoss(GaussianVAE(2)), "VQVAELoss needs a VQVAE"),
    ],
)
def test_bad_construction_is_a_clear_error(build, message):
    with pytest.raises(ValueError, match=message):
        build()


def test_identity_without_box_asks_for_one():
    with pytest.raises(ValueError, match="no prior box"):
        IdentityGoalModel(2).sample_prior(3)
