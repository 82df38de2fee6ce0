"""Where a goal-conditioned policy's training goals come from: codes of a goal model.

- :class:`PriorGoals`: the model's prior, ``z ~ p(z)`` (the paper's text). A VAE's prior can
  decode outside the explored space (into obstacles), since nothing ties it to the data.
- :class:`PosteriorGoals`: ``z ~ q(z|x)`` for an explored state ``x`` drawn uniformly (the
  original code's): every goal lies near an explored state.
- :class:`MixturePrior`: a prior learned from the data: a Gaussian mixture fitted (by
  scikit-learn's EM) to the encoder means of the explored states, the centres of the
  aggregate posterior ``q(z) = mean_x q(z|x)``. Goals are still "sampled from a prior", but
  from one that puts its mass where the encoder put the explored space.

Each sampler draws from a ``torch.Generator`` the caller owns, so runs are reproducible.

Example:
    >>> import torch
    >>> from agrl.modules import GaussianVAE, MixturePrior, PosteriorGoals
    >>> torch.manual_seed(0)
    <torch._C.Generator object at ...>
    >>> model = GaussianVAE(2, latent_dim=2)
    >>> states = torch.rand(500, 2)
    >>> generator = torch.Generator().manual_seed(0)
    >>> PosteriorGoals(model, states).sample(8, generator).shape
    torch.Size([8, 2])
    >>> MixturePrior(model, states, n_components=4, seed=0).sample(8, generator).shape
    torch.Size([8, 2])
"""

from __future__ import annotations

import abc

import numpy as np
import torch

from agrl.modules import _rng
from agrl.modules.goals.base import GoalModel, check_goal_batch, check_positive_int


class GoalSampler(abc.ABC):
    """Draws goal codes ``[n, code_dim]`` of a goal model.

    Attributes:
        name: what ``learn.goals`` calls it.
    """

    name: str

    def __init__(self, model: GoalModel) -> None:
        self.model = model

    @abc.abstractmethod
    def sample(self, n: int, generator: torch.Generator | None = None) -> torch.Tensor:
        """``n`` codes on the model's device."""


class PriorGoals(GoalSampler):
    """The goal model's own prior (``model.sample_prior``)."""

    name = "prior"

    def sample(self, n: int, generator: torch.Generator | None = None) -> torch.Tensor:
        return self.model.sample_prior(n, generator)


class PosteriorGoals(GoalSampler):
    """``z ~ q(z|x)`` for ``x`` drawn uniformly from ``goal_features`` ``[M, goal_dim]``.

    Raises:
        ValueError: ``goal_features`` empty or not ``[M, goal_dim]``.
    """

    name = "posterior"

    def __init__(self, model: GoalModel, goal_features: torch.Tensor) -> None:
        super().__init__(model)
        goals = check_goal_batch(goal_features, model.goal_dim)
        self.goal_features = goals.to(model.device, model.dtype)

    def sample(self, n: int, generator: torch.Generator | None = None) -> torch.Tensor:
        states = self.goal_features
        pick = _rng.randint(len(states), (int(n),), generator=generator, device=states.device)
        return self.model.sample_posterior(states[pick], generator)


class MixturePrior(GoalSampler):
    """A Gaussian mixture prior over a VAE's latent space, fitted to its aggregate posterior.

    A full-covariance Gaussian mixture of ``n_components`` is fitted to the encoder means
    ``mu(x)`` of ``goal_features`` with ``sklearn.mixture.GaussianMixture`` (seeded: the same
    data and seed give the same prior); :meth:`sample` then draws from it in torch. Fitted to
    the means rather than to posterior draws, its samples stay closer to the explored
    states, whose neighbourhood the decoder renders best.

    Args:
        model: a goal model with continuous codes (a VAE).
        goal_features: ``[M, goal_dim]`` explored states, e.g. the archive's goal features.
        n_components: mixture components (at most ``M``).
        seed: seeds EM's initialisation.

    Raises:
        ValueError: a model whose codes are not continuous (VQ-VAE one-hots, raw targets),
            or bad sizes.
    """

    name = "learned_prior"

    def __init__(
        self,
        model: GoalModel,
        goal_features: torch.Tensor,
        n_components: int = 256,
        seed: int = 0,
    ) -> None:
        from sklearn.mixture import GaussianMixture

        super().__init__(model)
        if model.kind != "vae":
            raise ValueError(
                f"a mixture prior is fitted to a VAE's continuous codes, not to {model.kind!r} "
                "codes: use the prior or the posterior"
            )
        check_positive_int(n_components, "n_components")
        goals = check_goal_batch(goal_features, model.goal_dim).to(model.device, model.dtype)
        with torch.no_grad():
            codes = model.encode(goals)
        mixture = GaussianMixture(
            n_components=min(n_components, len(codes)), covariance_type="full", random_state=seed
        ).fit(codes.cpu().double().numpy())
        as_tensor = lambda a: torch.as_tensor(np.asarray(a), dtype=model.dtype, device=model.device)  # noqa: E731
        self.weights = as_tensor(mixture.weights_)
        self.means = as_tensor(mixture.means_)
        self.scale_tril = torch.linalg.cholesky(as_tensor(mixture.covariances_))

    def sample(self, n: int, generator: torch.Generator | None = None) -> torch.Tensor:
        device = self.means.device
        component = _rng.multinomial(self.weights, int(n), generator=generator, device=device)
        eps = _rng.randn(
            (int(n), self.means.shape[-1]),
            generator=generator,
            device=device,
            dtype=self.means.dtype,
        )
        return self.means[component] + (self.scale_tril[component] @ eps.unsqueeze(-1)).squeeze(-1)


GOAL_SAMPLERS = ("prior", "posterior", "learned_prior")  # the names make_goal_sampler takes


def make_goal_sampler(
    name: str, model: GoalModel, goal_features: torch.Tensor | None = None, seed: int = 0
) -> GoalSampler:
    """The sampler ``name`` (one of :data:`GOAL_SAMPLERS`) of ``model``; ``posterior`` and
    ``learned_prior`` need the explored ``goal_features``.

    Raises:
        ValueError: an unknown name, or missing ``goal_features``.
    """
    if name == "prior":
        return PriorGoals(model)
    if name not in GOAL_SAMPLERS:
        allowed = ", ".join(GOAL_SAMPLERS)
        raise ValueError(f"unknown goal sampler {name!r}: expected one of {allowed}")
    if goal_features is None:
        raise ValueError(f"the {name} goal sampler needs the explored goal features")
    if name == "posterior":
        return PosteriorGoals(model, goal_features)
    return MixturePrior(model, goal_features, seed=seed)
