"""Quality of a trained goal model: reconstruction, KL, and feasibility of its prior (and of
its posterior's samples of the data).

Feasibility is the question that matters before hours of RL: when the learning stage
samples a code from the prior and decodes it, is the target a state the robot can be in?
It is measured with the goal-space geometry every agrl env exposes
(:class:`GoalSpaceGeometry`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import torch

from agrl.modules.explore.coverage import cell_weights
from agrl.modules.goals.base import GoalModel, check_goal_batch, check_positive_int
from agrl.modules.goals.samplers import GoalSampler, MixturePrior, PosteriorGoals, PriorGoals
from agrl.modules.goals.vae import GaussianVAE


@runtime_checkable
class GoalSpaceGeometry(Protocol):
    """What an env tells about its goal space (all agrl envs implement it).

    Attributes:
        num_coverage_cells: number of coverage bins of the goal space.
    """

    num_coverage_cells: int

    def is_valid_goal(self, goals: torch.Tensor) -> torch.Tensor:
        """``[..., goal_dim]`` goal features -> ``[...]`` bool: a state the agent can be in."""
        ...

    def coverage_cells(self, goals: torch.Tensor) -> torch.Tensor:
        """``[..., goal_dim]`` -> ``[...]`` long coverage-bin index, ``-1`` for invalid goals."""
        ...


@dataclass(frozen=True)
class GoalModelMetrics:
    """Quality of a goal model on an env and a data set (e.g. its training archive).

    Attributes:
        n_prior_samples: number of decoded prior samples the prior metrics use.
        feasibility: fraction of decoded prior samples (decoder means) that are valid goals.
        coverage: share of the env's valid space in coverage bins holding a valid decoded
            sample (bins weighted by space, as :func:`~agrl.modules.measure_coverage`).
        archive_coverage: the same share for the data's valid points.
        archive_recall: share of the data's occupied space that valid decoded samples
            also occupy (how much of the explored space the goal generator reaches).
        reconstruction_error: mean Euclidean distance, in goal-feature units, between a
            data point and the decoder mean of its code.
        kl: mean ``KL[q(z|s) || p(z)]`` over the data in nats, ``None`` for models without
            a Gaussian posterior (VQ-VAE, identity).
        posterior_feasibility: fraction of valid goals among the decoder means of codes drawn
            from the encoder's posterior of data points drawn uniformly (the training goals
            of ``learn.goals=posterior``), as many as the prior samples.
        learned_prior_feasibility: the same for codes of a :class:`MixturePrior` fitted to
            the data (``learn.goals=learned_prior``); ``None`` for models without continuous
            codes.
        learned_prior_coverage: the share of the valid space its decoded samples cover
            (as ``coverage``); ``None`` likewise.
    """

    n_prior_samples: int
    feasibility: float
    coverage: float
    archive_coverage: float
    archive_recall: float
    reconstruction_error: float
    kl: float | None
    posterior_feasibility: float
    learned_prior_feasibility: float | None
    learned_prior_coverage: float | None


@torch.no_grad()
def reconstruction_distances(model: GoalModel, goal_features: torch.Tensor) -> torch.Tensor:
    """Euclidean distance ``[n]`` between each goal ``[n, goal_dim]`` and the decoder mean of
    its code, ``decode(encode(goal))``."""
    goals = check_goal_batch(goal_features, model.goal_dim).to(model.device, model.dtype)
    mean, _ = model.decode(model.encode(goals))
    return (mean - goals).norm(dim=-1)


def reconstruction_error(model: GoalModel, goal_features: torch.Tensor) -> float:
    """Mean of :func:`reconstruction_distances` over goals ``[n, goal_dim]``."""
    return float(reconstruction_distances(model, goal_features).mean())


@torch.no_grad()
def kl_to_prior(model: GoalModel, goal_features: torch.Tensor) -> float | None:
    """Mean KL of the posterior to the prior over goals ``[n, goal_dim]``, or ``None``."""
    if not isinstance(model, GaussianVAE):
        return None
    goals = check_goal_batch(goal_features, model.goal_dim).to(model.device, model.dtype)
    return float(model.kl_to_prior(goals).mean())


@torch.no_grad()
def goal_model_metrics(
    model: GoalModel,
    env: GoalSpaceGeometry,
    goal_features: torch.Tensor,
    *,
    n_samples: int = 10_000,
    generator: torch.Generator | None = None,
) -> GoalModelMetrics:
    """Feasibility and coverage of the decoded prior, plus reconstruction and KL on data.

    Args:
        model: a trained goal model.
        env: anything with the :class:`GoalSpaceGeometry` methods (an agrl env).
        goal_features: ``[n, goal_dim]`` reference data, e.g. the archive's
            ``achieved_goal``.
        n_samples: prior samples to decode.
        generator: makes the prior samples reproducible.

    Returns:
        the :class:`GoalModelMetrics`.

    Raises:
        ValueError: ``env`` lacks the geometry protocol or answers with wrong shapes/ranges;
            bad ``goal_features``.

    Example:
        >>> import torch
        >>> from agrl.modules import IdentityGoalModel
        >>> class HalfSquare:  # valid iff x < 0.5; a 2 x 2 grid of bins over [0, 1]^2
        ...     num_coverage_cells = 4
        ...     def is_valid_goal(self, g):
        ...         return (g >= 0).all(-1) & (g <= 1).all(-1) & (g[..., 0] < 0.5)
        ...     def coverage_cells(self, g):
        ...         cell = (g[..., 0] >= 0.5).long() * 2 + (g[..., 1] >= 0.5).long()
        ...         return torch.where(self.is_valid_goal(g), cell, -1)
        >>> model = IdentityGoalModel(2, low=[0.0, 0.0], high=[1.0, 1.0])
        >>> m = goal_model_metrics(model, HalfSquare(), torch.tensor([[0.2, 0.2]]),
        ...                        generator=torch.Generator().manual_seed(0))
        >>> round(m.feasibility, 1), m.coverage, m.archive_recall
        (0.5, 0.5, 1.0)
    """
    if not isinstance(env, GoalSpaceGeometry):
        missing = [
            name
            for name in ("is_valid_goal", "coverage_cells", "num_coverage_cells")
            if not hasattr(env, name)
        ]
        raise ValueError(f"env {type(env).__name__} lacks the goal-space geometry: {missing}")
    check_positive_int(n_samples, "n_samples")
    num_cells = env.num_coverage_cells
    check_positive_int(num_cells, "env.num_coverage_cells")
    goals = check_goal_batch(goal_features, model.goal_dim).to(model.device, model.dtype)

    prior_valid, sample_bins = _decoded_quality(PriorGoals(model), env, n_samples, generator)
    archive_bins = _occupied(env, goals, num_cells)
    # Bins weighted by their share of the valid space, as in agrl.modules.measure_coverage.
    weights = cell_weights(env).to(sample_bins.device)
    archive_share = float(weights[archive_bins].sum())
    posterior_valid, _ = _decoded_quality(PosteriorGoals(model, goals), env, n_samples, generator)
    learned_feasibility = learned_coverage = None
    if model.kind == "vae":
        learned = MixturePrior(model, goals, seed=_seed_from(generator))
        learned_valid, learned_bins = _decoded_quality(learned, env, n_samples, generator)
        learned_feasibility = float(learned_valid.float().mean())
        learned_coverage = float(weights[learned_bins].sum())
    return GoalModelMetrics(
        n_prior_samples=n_samples,
        feasibility=float(prior_valid.float().mean()),
        coverage=float(weights[sample_bins].sum()),
        archive_coverage=archive_share,
        archive_recall=(
            float(weights[sample_bins & archive_bins].sum()) / archive_share
            if archive_share
            else 0.0
        ),
        reconstruction_error=reconstruction_error(model, goals),
        kl=kl_to_prior(model, goals),
        posterior_feasibility=float(posterior_valid.float().mean()),
        learned_prior_feasibility=learned_feasibility,
        learned_prior_coverage=learned_coverage,
    )


def _seed_from(generator: torch.Generator | None) -> int:
    """A seed drawn from ``generator`` (for a part seeded by an integer: scikit-learn's EM)."""
    device = torch.device("cpu") if generator is None else generator.device
    return int(torch.randint(0, 2**31 - 1, (), generator=generator, device=device))


def _decoded_quality(
    sampler: GoalSampler, env: GoalSpaceGeometry, n_samples: int, generator
) -> tuple[torch.Tensor, torch.Tensor]:
    """Whether each of ``n_samples`` decoded codes of ``sampler`` is valid ``[n]``, and the
    coverage bins they occupy ``[num_cells]``."""
    decoded, _ = sampler.model.decode(sampler.sample(n_samples, generator))
    valid = _env_answer(env.is_valid_goal(decoded), n_samples, torch.bool, "is_valid_goal")
    return valid, _occupied(env, decoded, env.num_coverage_cells)


def _occupied(env: GoalSpaceGeometry, goals: torch.Tensor, num_cells: int) -> torch.Tensor:
    """Bool ``[num_cells]``: the bins holding at least one valid goal of ``goals``."""
    cells = _env_answer(env.coverage_cells(goals), goals.shape[0], None, "coverage_cells").long()
    if bool((cells >= num_cells).any()) or bool((cells < -1).any()):
        raise ValueError(
            f"env.coverage_cells returned bins outside [-1, {num_cells - 1}] "
            f"(num_coverage_cells={num_cells})"
        )
    cells = cells[cells >= 0].to(goals.device)
    return torch.bincount(cells, minlength=num_cells) > 0


def _env_answer(answer: object, n: int, dtype: torch.dtype | None, method: str) -> torch.Tensor:
    """``answer`` checked to be a ``[n]`` tensor of ``dtype`` (``None``: any integer dtype)."""
    if not isinstance(answer, torch.Tensor) or answer.shape != (n,):
        shape = tuple(answer.shape) if isinstance(answer, torch.Tensor) else type(answer).__name__
        raise ValueError(
            f"env.{method} must return a [{n}] tensor for [{n}, goal_dim] goals, got {shape}"
        )
    if dtype is None:
        if answer.is_floating_point() or answer.is_complex() or answer.dtype == torch.bool:
            raise ValueError(f"env.{method} must return an integer tensor, got {answer.dtype}")
    elif answer.dtype != dtype:
        raise ValueError(f"env.{method} must return {dtype}, got {answer.dtype}")
    return answer
