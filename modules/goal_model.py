"""The goal-model interface shared by the discovery, learning and evaluation stages.

A goal model maps *goal features* (what an env writes under ``"achieved_goal"``: (x, y) for
the mobile robot, 7 joint angles for the arm) to *goal codes* (what a goal-conditioned policy
sees) and back. The Gaussian VAE (continuous latent), the VQ-VAE (one-hot of a codebook
entry) and the identity model (raw-goal baseline) all implement it, so the goal transform,
the evaluation and the reports never need to know which one they hold.
"""

from __future__ import annotations

import abc
import math

import torch
from torch import nn
from torchrl.data import TensorSpec


class GoalModel(nn.Module, abc.ABC):
    """Maps goal features <-> goal codes.

    Attributes:
        goal_dim: size of the goal features (the env's ``"achieved_goal"``).
        code_dim: size of the code a policy is conditioned on.
    """

    goal_dim: int
    code_dim: int

    @property
    @abc.abstractmethod
    def code_spec(self) -> TensorSpec:
        """Spec (shape ``[code_dim]``, kind) of one code, as a policy input."""

    @abc.abstractmethod
    def normalize(self, goal_features: torch.Tensor) -> torch.Tensor:
        """Goal features -> the model's normalised space (where rewards are computed)."""

    @abc.abstractmethod
    def encode(self, goal_features: torch.Tensor) -> torch.Tensor:
        """Deterministic code of goal features ``[..., goal_dim] -> [..., code_dim]``."""

    @abc.abstractmethod
    def decode_normalized(self, code: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Decoder mean and log-variance of a code, in the normalised space."""

    @abc.abstractmethod
    def denormalize(self, normalized: torch.Tensor) -> torch.Tensor:
        """Normalised space -> goal features (inverse of :meth:`normalize`)."""

    @abc.abstractmethod
    def sample_prior(self, n: int, generator: torch.Generator | None = None) -> torch.Tensor:
        """``n`` codes from the model's prior, ``[n, code_dim]``."""

    def decode(self, code: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Decoder mean and log-variance of a code, in goal-feature units."""
        mean, log_var = self.decode_normalized(code)
        return self.denormalize(mean), log_var + 2 * torch.log(self._scale_for(mean))

    def log_prob(self, goal_features: torch.Tensor, code: torch.Tensor) -> torch.Tensor:
        """Log-density of goal features under the decoder's diagonal Gaussian (paper eq. 6).

        Computed in the normalised space, summed over the goal dimensions: ``[...]``.
        """
        mean, log_var = self.decode_normalized(code)
        x = self.normalize(goal_features)
        return -0.5 * (
            (x - mean).pow(2) * torch.exp(-log_var) + log_var + math.log(2 * math.pi)
        ).sum(-1)

    def _scale_for(self, like: torch.Tensor) -> torch.Tensor:
        """Per-dimension scale of the normalisation (for log-variance units)."""
        ones = torch.ones_like(like)
        return self.denormalize(ones) - self.denormalize(torch.zeros_like(like))
