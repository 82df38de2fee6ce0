"""Gaussian VAE goal model (paper section IV-B, eq. 5) and its negative-ELBO loss."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import torch
from tensordict import TensorDictBase
from tensordict.nn import InteractionType, TensorDictModule, interaction_type
from torch import nn
from torchrl.data import Unbounded

from agrl.modules import _rng
from agrl.modules.goals.base import (
    NORMALIZED_GOAL_KEY,
    GoalModel,
    check_positive_int,
)
from agrl.modules.goals.gaussian_mlp import (
    GaussianMLP,
    check_clamp,
    check_hidden_sizes,
    gaussian_decoder,
    network_config,
)
from agrl.modules.goals.loss import GoalModelLoss

Z_LOC_KEY = "z_loc"
Z_LOG_VAR_KEY = "z_log_var"
Z_KEY = "z"

# Interaction types under which the latent sampler returns the posterior mean.
_DETERMINISTIC = (
    InteractionType.MODE,
    InteractionType.MEDIAN,
    InteractionType.MEAN,
    InteractionType.DETERMINISTIC,
)


def gaussian_sample(
    loc: torch.Tensor, log_var: torch.Tensor, generator: torch.Generator | None = None
) -> torch.Tensor:
    """Reparameterised draw ``loc + exp(log_var / 2) * eps`` (differentiable in both)."""
    eps = _rng.randn(tuple(loc.shape), generator=generator, device=loc.device, dtype=loc.dtype)
    return loc + torch.exp(0.5 * log_var) * eps


def kl_to_standard_normal(loc: torch.Tensor, log_var: torch.Tensor) -> torch.Tensor:
    """``KL[N(loc, exp(log_var)) || N(0, I)]``, summed over the last dimension."""
    return 0.5 * (loc.pow(2) + log_var.exp() - 1 - log_var).sum(-1)


class GaussianSampler(nn.Module):
    """``(loc, log_var) -> z``: a reparameterised draw, or ``loc`` in deterministic modes.

    Under ``tensordict.nn.set_interaction_type("mode"|"mean"|"median"|"deterministic")``
    (torchrl's ``set_exploration_type`` too) it returns ``loc``; otherwise it samples with
    torch's global RNG.
    """

    def forward(self, loc: torch.Tensor, log_var: torch.Tensor) -> torch.Tensor:
        if interaction_type() in _DETERMINISTIC:
            return loc
        return gaussian_sample(loc, log_var)


class GaussianVAE(GoalModel):
    """Gaussian VAE over goal features: ``q(z|s)`` and ``q(s|z)`` both diagonal Gaussians.

    The encoder maps normalised goal features to ``(mu_z, log sigma_z^2)``; the decoder,
    mirroring the hidden sizes, maps a latent to ``(mu_s, log sigma_s^2)`` in the normalised
    space (paper eq. 5). The prior is ``N(0, I)``; a code is the latent itself.

    TensorDict modules (wire them with other TorchRL code by their keys):

    - ``normalizer``: ``"achieved_goal"`` -> ``"goal_normalized"``
    - ``encoder``: ``"goal_normalized"`` -> ``"z_loc"``, ``"z_log_var"``
    - ``sampler``: ``"z_loc"``, ``"z_log_var"`` -> ``"z"`` (see :class:`GaussianSampler`)
    - ``decoder``: ``"z"`` -> ``"recon_loc"``, ``"recon_log_var"`` (normalised space)

    Calling the model on a tensordict runs the four in that order.

    Args:
        goal_dim: size of the goal features.
        latent_dim: size of the latent (the code a policy sees).
        hidden_sizes: encoder hidden widths; the decoder uses them reversed.
        activation: a key of :data:`agrl.modules.goals.gaussian_mlp.ACTIVATIONS`.
        decoder_log_var_clamp: optional ``(low, high)`` soft clamp of the decoder
            log-variance (normalised space); ``None`` leaves it free.
        normalize: standardise the goal features (see :class:`~agrl.modules.GoalModel`).

    Example:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> vae = GaussianVAE(goal_dim=2, latent_dim=2, hidden_sizes=[32, 32])
        >>> td = vae(TensorDict(achieved_goal=torch.randn(8, 2), batch_size=[8]))
        >>> td["z"].shape, td["recon_log_var"].shape
        (torch.Size([8, 2]), torch.Size([8, 2]))
        >>> mean, log_var = vae.decode(vae.sample_prior(4, torch.Generator().manual_seed(0)))
        >>> mean.shape
        torch.Size([4, 2])
    """

    kind = "vae"

    def __init__(
        self,
        goal_dim: int,
        latent_dim: int = 2,
        hidden_sizes: Sequence[int] = (64, 64),
        activation: str = "relu",
        decoder_log_var_clamp: Sequence[float] | None = (-2.0, 2.0),
        normalize: bool = True,
    ) -> None:
        check_positive_int(latent_dim, "latent_dim")
        super().__init__(goal_dim, latent_dim, normalize)
        self.latent_dim = int(latent_dim)
        self.hidden_sizes = check_hidden_sizes(hidden_sizes)
        self.activation = activation
        self.decoder_log_var_clamp = check_clamp(decoder_log_var_clamp)
        self.encoder = TensorDictModule(
            GaussianMLP(goal_dim, latent_dim, self.hidden_sizes, activation),
            in_keys=[NORMALIZED_GOAL_KEY],
            out_keys=[Z_LOC_KEY, Z_LOG_VAR_KEY],
        )
        self.sampler = TensorDictModule(
            GaussianSampler(), in_keys=[Z_LOC_KEY, Z_LOG_VAR_KEY], out_keys=[Z_KEY]
        )
        self.decoder = gaussian_decoder(
            latent_dim,
            goal_dim,
            self.hidden_sizes,
            activation,
            self.decoder_log_var_clamp,
            in_key=Z_KEY,
        )

    @property
    def config(self) -> dict[str, Any]:
        return {
            "goal_dim": self.goal_dim,
            "latent_dim": self.latent_dim,
            **network_config(self),
        }

    @property
    def code_spec(self) -> Unbounded:
        return Unbounded(shape=(self.latent_dim,), device=self.device, dtype=self.dtype)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        for module in (self.normalizer, self.encoder, self.sampler, self.decoder):
            tensordict = module(tensordict)
        return tensordict

    def posterior(self, goal_features: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Encoder mean and log-variance of goal features, ``[..., latent_dim]`` each."""
        return self.encoder.module(self.normalize(goal_features))

    def encode(self, goal_features: torch.Tensor) -> torch.Tensor:
        return self.posterior(goal_features)[0]

    def decode_normalized(self, code: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.decoder.module(self._input(code, self.latent_dim, "code"))

    def sample_prior(self, n: int, generator: torch.Generator | None = None) -> torch.Tensor:
        return _rng.randn(
            (int(n), self.latent_dim), generator=generator, device=self.device, dtype=self.dtype
        )

    def sample_posterior(
        self, goal_features: torch.Tensor, generator: torch.Generator | None = None
    ) -> torch.Tensor:
        """``z = mu(s) + sigma(s) eps``: a draw from ``q(z|s)`` (the original code's training
        goals: near an explored state, where the prior's samples may fall anywhere)."""
        return gaussian_sample(*self.posterior(goal_features), generator=generator)

    def kl_to_prior(self, goal_features: torch.Tensor) -> torch.Tensor:
        """``KL[q(z|s) || N(0, I)]`` per goal, in nats: ``[...]``."""
        return kl_to_standard_normal(*self.posterior(goal_features))


class VAELoss(GoalModelLoss):
    """Negative ELBO of a :class:`GaussianVAE`: reconstruction + ``beta`` * KL to ``N(0, I)``.

    The KL is summed over the latent dimensions and averaged over the batch; the
    reconstruction is summed over the goal dimensions and reduced over the batch by
    ``reduction`` (``"sum"`` by default, as in the original implementation, so ``beta``
    keeps the meaning of its published values).

    Terms: ``loss_reconstruction``, ``loss_kl`` (``beta`` * KL) and ``kl`` (the unweighted
    KL, a diagnostic not added to the loss).

    Args:
        model: the VAE to train.
        beta: weight of the KL term.
        reconstruction: ``"gaussian_nll"`` or ``"mse"`` (see :class:`GoalModelLoss`).
        reduction: ``"sum"`` or ``"mean"`` over the batch (see :class:`GoalModelLoss`).

    Example:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> vae = GaussianVAE(goal_dim=2, hidden_sizes=[16])
        >>> loss = VAELoss(vae, beta=1.0)
        >>> terms = loss(TensorDict(achieved_goal=torch.randn(32, 2), batch_size=[32]))
        >>> sorted(terms.keys())
        ['kl', 'loss_kl', 'loss_reconstruction']
    """

    def __init__(
        self,
        model: GaussianVAE,
        *,
        beta: float = 10.0,
        reconstruction: str = "gaussian_nll",
        reduction: str = "sum",
    ) -> None:
        if not isinstance(model, GaussianVAE):
            raise ValueError(f"VAELoss needs a GaussianVAE, got {type(model).__name__}")
        if not beta >= 0:
            raise ValueError(f"beta must be >= 0, got {beta!r}")
        super().__init__(model, reconstruction=reconstruction, reduction=reduction)
        self.beta = float(beta)

    @property
    def term_names(self) -> tuple[str, ...]:
        return ("loss_reconstruction", "loss_kl", "kl")

    def loss_terms(
        self, goal_normalized: torch.Tensor, generator: torch.Generator | None = None
    ) -> dict[str, torch.Tensor]:
        z_loc, z_log_var = self.model.encoder.module(goal_normalized)
        z = gaussian_sample(z_loc, z_log_var, generator)
        loc, log_var = self.model.decoder.module(z)
        kl = kl_to_standard_normal(z_loc, z_log_var).mean()
        return {
            "loss_reconstruction": self._reconstruction(goal_normalized, loc, log_var),
            "loss_kl": self.beta * kl,
            "kl": kl.detach(),
        }
