"""Goal-model metrics on a hand-made goal space with known answers."""

from __future__ import annotations

import math

import pytest
import torch

from agrl.modules import (
    GaussianVAE,
    GoalModelMetrics,
    GoalSpaceGeometry,
    IdentityGoalModel,
    goal_model_metrics,
    kl_to_prior,
    reconstruction_error,
)


class HalfSquare:
    """Goal space [0, 1]^2, valid where x < 0.5; coverage bins: a 4 x 4 grid, ``4 * ix + iy``."""

    num_coverage_cells = 16

    def is_valid_goal(self, goals):
        inside = ((goals >= 0) & (goals < 1)).all(-1)
        return inside & (goals[..., 0] < 0.5)

    def coverage_cells(self, goals):
        cell = (goals[..., 0] * 4).floor().long() * 4 + (goals[..., 1] * 4).floor().long()
        return torch.where(self.is_valid_goal(goals), cell, -1)


# Decoded prior samples: three valid (bins 0, 2 and 7), two invalid, one off the map.
DECODED = torch.tensor([[0.1, 0.1], [0.1, 0.6], [0.3, 0.9], [0.7, 0.2], [0.9, 0.9], [1.5, 0.5]])
# The "archive": bins 0, 5, 2 and 4.
ARCHIVE = torch.tensor([[0.1, 0.15], [0.35, 0.35], [0.2, 0.7], [0.4, 0.1]])


class FixedPrior(IdentityGoalModel):
    """Identity goal model whose prior samples are the rows of ``DECODED``, in order."""

    def sample_prior(self, n, generator=None):
        return DECODED.repeat(math.ceil(n / len(DECODED)), 1)[:n]


def test_hand_made_case_has_the_expected_numbers():
    model = FixedPrior(2, normalize=False)
    metrics = goal_model_metrics(model, HalfSquare(), ARCHIVE, n_samples=6)
    assert isinstance(metrics, GoalModelMetrics)
    assert metrics.n_prior_samples == 6
    assert metrics.feasibility == pytest.approx(3 / 6)
    assert metrics.coverage == pytest.approx(3 / 16)  # bins 0, 2, 7
    assert metrics.archive_coverage == pytest.approx(4 / 16)  # bins 0, 2, 4, 5
    assert metrics.archive_recall == pytest.approx(2 / 4)  # bins 0 and 2 are shared
    assert metrics.reconstruction_error == pytest.approx(0.0, abs=1e-6)
    assert metrics.kl is None
    assert metrics.posterior_feasibility == 1.0  # the identity's posterior: archive points


def test_posterior_feasibility_counts_the_valid_decoded_posterior_samples():
    archive = torch.cat((ARCHIVE, torch.tensor([[0.8, 0.8]])))  # one invalid point in five
    model = FixedPrior(2, normalize=False)
    metrics = goal_model_metrics(
        model, HalfSquare(), archive, n_samples=5000, generator=torch.Generator().manual_seed(0)
    )
    assert metrics.posterior_feasibility == pytest.approx(4 / 5, abs=0.02)


def test_uniform_prior_over_the_square_is_half_feasible():
    model = IdentityGoalModel(2, low=[0.0, 0.0], high=[0.999, 0.999])
    model.fit_statistics(ARCHIVE)
    metrics = goal_model_metrics(
        model, HalfSquare(), ARCHIVE, n_samples=4000, generator=torch.Generator().manual_seed(0)
    )
    assert metrics.feasibility == pytest.approx(0.5, abs=0.03)
    assert metrics.coverage == pytest.approx(8 / 16)  # the whole valid half
    assert metrics.archive_recall == 1.0


def test_vae_metrics_match_their_definitions():
    torch.manual_seed(0)
    vae = GaussianVAE(2, hidden_sizes=[8])
    vae.fit_statistics(ARCHIVE)
    metrics = goal_model_metrics(vae, HalfSquare(), ARCHIVE, n_samples=100)
    with torch.no_grad():
        recon, _ = vae.decode(vae.encode(ARCHIVE))
    expected_error = (recon - ARCHIVE).norm(dim=-1).mean()
    assert metrics.reconstruction_error == pytest.approx(float(expected_error), rel=1e-5)
    assert reconstruction_error(vae, ARCHIVE) == pytest.approx(float(expected_error), rel=1e-5)
    assert metrics.kl == pytest.approx(float(vae.kl_to_prior(ARCHIVE).mean()), rel=1e-5)
    assert kl_to_prior(vae, ARCHIVE) == metrics.kl
    assert 0 <= metrics.feasibility <= 1 and 0 <= metrics.coverage <= 1


def test_prior_samples_follow_the_generator():
    model = IdentityGoalModel(2, low=[0.0, 0.0], high=[1.0, 1.0])
    model.fit_statistics(ARCHIVE)
    runs = [
        goal_model_metrics(
            model, HalfSquare(), ARCHIVE, n_samples=997, generator=torch.Generator().manual_seed(s)
        )
        for s in (1, 1, 2)
    ]
    assert runs[0] == runs[1] and runs[0] != runs[2]


def test_hand_made_env_satisfies_the_protocol():
    assert isinstance(HalfSquare(), GoalSpaceGeometry)


class NoGeometry:
    num_coverage_cells = 4


class WrongShape(HalfSquare):
    def is_valid_goal(self, goals):
        return super().is_valid_goal(goals)[:-1]


class FloatCells(HalfSquare):
    def coverage_cells(self, goals):
        return super().coverage_cells(goals).float()


class CellsOutOfRange(HalfSquare):
    num_coverage_cells = 3


@pytest.mark.parametrize(
    ("env", "message"),
    [
        (NoGeometry(), r"lacks the goal-space geometry: \['is_valid_goal', 'coverage_cells'\]"),
        (WrongShape(), r"env.is_valid_goal must return a \[6\] tensor"),
        (FloatCells(), "env.coverage_cells must return an integer tensor"),
        (CellsOutOfRange(), r"bins outside \[-1, 2\]"),
    ],
)
def test_bad_env_is_a_clear_error(env, message):
    with pytest.raises(ValueError, match=message):
        goal_model_metrics(FixedPrior(2, normalize=False), env, ARCHIVE, n_samples=6)


@pytest.mark.parametrize(
    ("goals", "message"),
    [
        (torch.empty(0, 2), "goal_features is empty"),
        (torch.zeros(3, 7), r"goal_features must have shape \[n, 2\]"),
        (torch.tensor([[float("nan"), 0.0]]), "NaN/inf"),
    ],
)
def test_bad_data_is_a_clear_error(goals, message):
    with pytest.raises(ValueError, match=message):
        goal_model_metrics(FixedPrior(2, normalize=False), HalfSquare(), goals, n_samples=6)
