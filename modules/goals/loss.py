"""Base class of the goal models' training losses (torchrl ``LossModule`` style)."""

from __future__ import annotations

import abc
from dataclasses import dataclass

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.utils import NestedKey
from torchrl.objectives import LossModule

from agrl.modules.goals.base import GOAL_KEY, LOG_2PI, GoalModel

RECONSTRUCTIONS = ("gaussian_nll", "mse")
REDUCTIONS = ("sum", "mean")


class GoalModelLoss(LossModule):
    """A goal model's loss: a TensorDict of named terms; the ``"loss_*"`` terms sum to the loss.

    ``forward(tensordict)`` reads raw goal features under ``tensor_keys.goal`` (default
    ``"achieved_goal"``; change it with ``set_keys(goal=...)``), normalises them with the
    model and returns a ``TensorDict`` of scalar terms, as torchrl losses do. The training
    loop calls :meth:`loss_terms` on already normalised tensors instead, which skips the
    per-batch TensorDict construction.

    Args:
        model: the goal model to train.
        reconstruction: ``"gaussian_nll"`` (negative log-likelihood under the decoder's
            Gaussian, which learns the decoder variance) or ``"mse"`` (squared error of the
            decoder mean; the variance head then gets no gradient).
        reduction: how the per-sample reconstruction term is reduced over the batch:
            ``"mean"``, or ``"sum"`` (the original implementation's VAE; the weight of the
            other terms relative to reconstruction then shrinks with the batch size).
    """

    @dataclass
    class _AcceptedKeys:
        """Configurable TensorDict keys.

        Attributes:
            goal: raw goal features ``[*batch, goal_dim]``.
        """

        goal: NestedKey = GOAL_KEY

    def __init__(self, model: GoalModel, *, reconstruction: str, reduction: str) -> None:
        super().__init__()
        if reconstruction not in RECONSTRUCTIONS:
            raise ValueError(
                f"reconstruction must be one of {RECONSTRUCTIONS}, got {reconstruction!r}"
            )
        if reduction not in REDUCTIONS:
            raise ValueError(f"reduction must be one of {REDUCTIONS}, got {reduction!r}")
        self.model = model
        self.reconstruction = reconstruction
        self.reduction = reduction

    @property
    def in_keys(self) -> list[NestedKey]:
        return [self.tensor_keys.goal]

    @property
    def out_keys(self) -> list[str]:
        return list(self.term_names)

    @property
    @abc.abstractmethod
    def term_names(self) -> tuple[str, ...]:
        """Names of the terms :meth:`loss_terms` returns, in order."""

    @abc.abstractmethod
    def loss_terms(
        self, goal_normalized: torch.Tensor, generator: torch.Generator | None = None
    ) -> dict[str, torch.Tensor]:
        """Scalar terms on a batch of normalised goal features ``[batch, goal_dim]``.

        Args:
            goal_normalized: goal features already passed through ``model.normalize``.
            generator: drives the loss's randomness (e.g. the VAE's latent noise).
        """

    def on_epoch_end(self, generator: torch.Generator | None = None) -> dict[str, float]:
        """Hook run by the training loop after each epoch's optimiser steps.

        Returns:
            extra per-epoch metrics (none by default).
        """
        return {}

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        goal = self.model.normalize(tensordict.get(self.tensor_keys.goal))
        terms = self.loss_terms(goal.reshape(-1, self.model.goal_dim))
        return TensorDict(terms, batch_size=[], device=goal.device)

    def _reconstruction(
        self, x: torch.Tensor, loc: torch.Tensor, log_var: torch.Tensor
    ) -> torch.Tensor:
        """Reconstruction term of ``x`` ``[batch, goal_dim]`` under the decoder's Gaussian."""
        # One sum over all elements (not per sample, then over the batch): the same value
        # with fewer autograd nodes, which is what a step of these small networks costs.
        if self.reconstruction == "gaussian_nll":
            total = 0.5 * ((x - loc).pow(2) * torch.exp(-log_var) + log_var + LOG_2PI).sum()
        else:
            total = (x - loc).pow(2).sum()
        return total if self.reduction == "sum" else total / x.shape[0]
