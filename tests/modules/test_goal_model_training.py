"""fit_goal_model: learning on toy data, determinism, code usage, and bad input."""

from __future__ import annotations

import math

import pytest
import torch

from agrl.modules import (
    VQVAE,
    EpochMetrics,
    GaussianVAE,
    IdentityGoalModel,
    VAELoss,
    VQVAELoss,
    fit_goal_model,
)

LOW, HIGH = torch.tensor([100.0, 50.0]), torch.tensor([140.0, 70.0])


def rectangle(n=1000, seed=0):
    """Uniform points over a 40 x 20 rectangle away from the origin (needs normalising)."""
    u = torch.rand(n, 2, generator=torch.Generator().manual_seed(seed))
    return LOW + (HIGH - LOW) * u


def ring_of_clusters(n=1000, k=10, seed=0):
    """``k`` tight, well-separated clusters on a circle; returns (points, cluster labels)."""
    angles = torch.arange(k) * 2 * math.pi / k
    centres = 5 * torch.stack([angles.cos(), angles.sin()], -1)
    labels = torch.arange(n) % k
    noise = 0.2 * torch.randn(n, 2, generator=torch.Generator().manual_seed(seed))
    return centres[labels] + noise, labels


def train_vae(data, seed=0, epochs=40, **loss_kwargs):
    torch.manual_seed(seed)
    vae = GaussianVAE(2, latent_dim=2, hidden_sizes=[32, 32])
    loss = VAELoss(vae, **({"beta": 1.0} | loss_kwargs))
    history = fit_goal_model(
        vae, loss, data, epochs=epochs, batch_size=100, lr=3e-3,
        generator=torch.Generator().manual_seed(1),
    )  # fmt: skip
    return vae, history


def test_vae_loss_decreases_and_decoded_prior_covers_the_data():
    data = rectangle()
    vae, history = train_vae(data)
    assert history[-1].loss < history[0].loss - 100
    assert history[-1].terms["loss_reconstruction"] < history[0].terms["loss_reconstruction"]
    with torch.no_grad():
        decoded, _ = vae.decode(vae.sample_prior(2000, torch.Generator().manual_seed(2)))
    inside = ((decoded >= LOW - 1) & (decoded <= HIGH + 1)).all(-1).float().mean()
    assert inside > 0.9
    # Every 5 x 5 cell of the rectangle holds decoded prior samples.
    cells = ((decoded - LOW) // 5).long()
    ok = ((cells >= 0) & (cells < torch.tensor([8, 4]))).all(-1)
    assert len(set((cells[ok, 0] * 4 + cells[ok, 1]).tolist())) == 32
    # ... and every data point has a decoded prior sample close by.
    assert torch.cdist(data, decoded).min(1).values.quantile(0.95) < 2.0


def test_vae_decoder_variance_is_learned():
    # y's noise grows with x: a 1-D latent can encode x but not the noise, so the decoder
    # variance of y must follow the noise level (true log-variances: -5.3 and -1.5).
    gen = torch.Generator().manual_seed(0)
    x = torch.rand(1000, generator=gen)
    data = torch.stack([x, (0.02 + 0.5 * x) * torch.randn(1000, generator=gen)], -1)
    torch.manual_seed(0)
    vae = GaussianVAE(2, latent_dim=1, hidden_sizes=[32, 32], decoder_log_var_clamp=None)
    fit_goal_model(
        vae, VAELoss(vae, beta=1.0, reduction="mean"), data, epochs=40, batch_size=100,
        lr=3e-3, generator=torch.Generator().manual_seed(1),
    )  # fmt: skip
    probes = torch.tensor([[0.1, 0.0], [0.9, 0.0]])
    _, log_var = vae.decode(vae.encode(probes))
    true = torch.log(torch.tensor([0.07, 0.47]) ** 2)
    assert torch.allclose(log_var[:, 1], true, atol=0.7)


def test_mse_reconstruction_trains_the_mean_only():
    torch.manual_seed(0)
    vae = GaussianVAE(2, latent_dim=2, hidden_sizes=[32, 32])
    heads = vae.decoder.module.net[-1]  # rows [:2]: mean head, rows [2:]: log-variance head
    before = heads.weight.detach().clone()
    history = fit_goal_model(
        vae, VAELoss(vae, reconstruction="mse", reduction="mean"), rectangle(400), epochs=15,
        batch_size=100, lr=3e-3, generator=torch.Generator().manual_seed(1),
    )  # fmt: skip
    assert history[-1].terms["loss_reconstruction"] < history[0].terms["loss_reconstruction"]
    assert not torch.equal(heads.weight[:2], before[:2])
    assert torch.equal(heads.weight[2:], before[2:])


def test_training_is_deterministic_given_the_generator():
    data = rectangle(300)
    a, history_a = train_vae(data, epochs=5)
    b, history_b = train_vae(data, epochs=5)
    assert [m.loss for m in history_a] == [m.loss for m in history_b]
    for pa, pb in zip(a.state_dict().values(), b.state_dict().values(), strict=True):
        assert torch.equal(pa, pb)
    torch.manual_seed(0)
    c = GaussianVAE(2, latent_dim=2, hidden_sizes=[32, 32])
    fit_goal_model(
        c, VAELoss(c, beta=1.0), data, epochs=5, batch_size=100, lr=3e-3,
        generator=torch.Generator().manual_seed(2),
    )  # fmt: skip
    assert not torch.equal(c.decoder.module.net[0].weight, a.decoder.module.net[0].weight)


def test_callback_gets_one_metrics_per_epoch():
    seen = []
    data = rectangle(250)
    torch.manual_seed(0)
    vae = GaussianVAE(2, hidden_sizes=[8])
    history = fit_goal_model(
        vae, VAELoss(vae), data, epochs=3, batch_size=100, lr=1e-3, callback=seen.append
    )
    assert seen == history and [m.epoch for m in seen] == [0, 1, 2]
    metrics = seen[-1]
    assert isinstance(metrics, EpochMetrics)
    assert metrics.samples == 250 and metrics.samples_per_second > 0
    assert set(metrics.terms) == {"loss_reconstruction", "loss_kl", "kl"}
    assert math.isclose(
        metrics.loss,
        metrics.terms["loss_reconstruction"] + metrics.terms["loss_kl"],
        rel_tol=1e-4,
    )


def test_normaliser_is_fitted_on_the_training_data():
    data = rectangle(500)
    torch.manual_seed(0)
    vae = GaussianVAE(2, hidden_sizes=[8])
    fit_goal_model(vae, VAELoss(vae), data, epochs=1, batch_size=100)
    assert torch.allclose(vae.normalizer.loc, data.mean(0))
    assert torch.allclose(vae.normalizer.scale, data.std(0, correction=0))


def test_vq_codes_are_all_used_on_clustered_data():
    data, labels = ring_of_clusters()
    torch.manual_seed(0)
    vq = VQVAE(2, num_codes=10, embedding_dim=8, hidden_sizes=[32, 32])
    history = fit_goal_model(
        vq, VQVAELoss(vq), data, epochs=40, batch_size=100, lr=3e-3,
        generator=torch.Generator().manual_seed(1),
    )  # fmt: skip
    codes = vq.code_index(data)
    assert codes.unique().numel() == 10
    # One code per cluster: the codes are a relabelling of the clusters.
    assert len(set(zip(labels.tolist(), codes.tolist(), strict=True))) == 10
    assert history[-1].extra["codes_used"] == 10
    assert sum(m.extra["codes_restarted"] for m in history) > 0
    # Without restarts, the same run leaves codes dead.
    torch.manual_seed(0)
    vq = VQVAE(2, num_codes=10, embedding_dim=8, hidden_sizes=[32, 32])
    fit_goal_model(
        vq, VQVAELoss(vq, restart_dead_codes=False), data, epochs=40, batch_size=100, lr=3e-3,
        generator=torch.Generator().manual_seed(1),
    )  # fmt: skip
    assert vq.code_index(data).unique().numel() < 10


def test_dead_code_is_restarted_on_data():
    data, _ = ring_of_clusters(200)
    torch.manual_seed(0)
    vq = VQVAE(2, num_codes=4, embedding_dim=2, hidden_sizes=[16])
    with torch.no_grad():
        vq.codebook[3] = 1e3  # far from every encoder output: never chosen
    loss = VQVAELoss(vq)
    history = fit_goal_model(
        vq, loss, data, epochs=1, batch_size=50, lr=1e-3,
        generator=torch.Generator().manual_seed(0),
    )  # fmt: skip
    assert history[0].extra["codes_restarted"] >= 1
    assert vq.codebook[3].abs().max() < 100  # moved onto an encoder output
    assert int(loss.code_usage.sum()) == 0  # usage counts reset for the next epoch


def test_identity_model_needs_no_training():
    data = rectangle(100)
    model = IdentityGoalModel(2)
    assert fit_goal_model(model, None, data, epochs=0) == []
    assert torch.equal(model.low, data.min(0).values)
    with pytest.raises(ValueError, match="needs a loss_module"):
        fit_goal_model(model, None, data, epochs=3)


@pytest.mark.parametrize(
    ("goals", "message"),
    [
        (torch.empty(0, 2), "goal_features is empty"),
        (torch.zeros(10, 3), r"goal_features must have shape \[n, 2\]"),
        (torch.zeros(10), r"goal_features must have shape \[n, 2\]"),
        (torch.tensor([[1.0, 2.0], [float("nan"), 0.0]]), r"1 row\(s\) with NaN/inf"),
        (torch.tensor([[1.0, float("inf")]]), "NaN/inf"),
        ([[1.0, 2.0]], "must be a torch.Tensor"),
    ],
)
def test_bad_data_is_a_clear_error(goals, message):
    vae = GaussianVAE(2, hidden_sizes=[8])
    with pytest.raises(ValueError, match=message):
        fit_goal_model(vae, VAELoss(vae), goals, epochs=1)


@pytest.mark.parametrize(
    ("settings", "message"),
    [
        ({"epochs": -1}, "epochs must be an integer >= 0"),
        ({"epochs": 1, "batch_size": 0}, "batch_size must be a positive integer"),
        ({"epochs": 1, "lr": 0.0}, "lr must be a positive number"),
        ({"epochs": 1, "lr": float("nan")}, "lr must be a positive number"),
    ],
)
def test_bad_settings_are_a_clear_error(settings, message):
    vae = GaussianVAE(2, hidden_sizes=[8])
    with pytest.raises(ValueError, match=message):
        fit_goal_model(vae, VAELoss(vae), rectangle(10), **settings)


def test_loss_of_another_model_is_refused():
    vae = GaussianVAE(2, hidden_sizes=[8])
    with pytest.raises(ValueError, match="built for another model"):
        fit_goal_model(vae, VAELoss(GaussianVAE(2)), rectangle(10), epochs=1)


def test_divergence_is_reported():
    torch.manual_seed(0)
    vae = GaussianVAE(2, hidden_sizes=[8], decoder_log_var_clamp=None)
    with pytest.raises(ValueError, match="training diverged at epoch"):
        fit_goal_model(vae, VAELoss(vae), rectangle(200), epochs=20, batch_size=50, lr=1e12)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
def test_training_on_cuda_with_a_cpu_generator():
    data = rectangle(300)
    torch.manual_seed(0)
    vae = GaussianVAE(2, hidden_sizes=[16]).to("cuda")
    history = fit_goal_model(
        vae, VAELoss(vae), data, epochs=3, batch_size=100, lr=1e-3,
        generator=torch.Generator().manual_seed(0),
    )  # fmt: skip
    assert len(history) == 3 and math.isfinite(history[-1].loss)
    code = vae.sample_prior(4, torch.Generator().manual_seed(0))
    assert code.device.type == "cuda" and vae.decode(code)[0].device.type == "cuda"
    vq = VQVAE(2, hidden_sizes=[16]).to("cuda")
    fit_goal_model(vq, VQVAELoss(vq), data, epochs=2, batch_size=100, lr=1e-3)
    assert vq.encode(data.cuda()).device.type == "cuda"
