"""The goal-model interface shared by the discovery, learning and evaluation stages.

A goal model maps *goal features* (what an env writes under ``"achieved_goal"``: (x, y) for
the mobile robot, 7 joint angles for the arm) to *goal codes* (what a goal-conditioned policy
sees) and back. The Gaussian VAE (continuous latent), the VQ-VAE (one-hot of a codebook
entry) and the identity model (raw-goal baseline) all implement it, so the goal transform,
the evaluation and the reports never need to know which one they hold.

Every goal model owns a :class:`~agrl.modules.goals.standardizer.Standardizer` fitted on the
training data (:meth:`GoalModel.fit_statistics`); the decoder works in that normalised
space, which is also where the goal rewards are computed.
"""

from __future__ import annotations

import abc
import math
from typing import Any, ClassVar

import torch
from torch import nn
from torchrl.data import TensorSpec

from agrl.modules.goals.standardizer import Standardizer

#: TensorDict key of the goal features (the envs' contract).
GOAL_KEY = "achieved_goal"
#: TensorDict key of the goal features in the model's normalised space.
NORMALIZED_GOAL_KEY = "goal_normalized"
#: TensorDict keys of the decoder's Gaussian (normalised space).
RECON_LOC_KEY = "recon_loc"
RECON_LOG_VAR_KEY = "recon_log_var"

#: ``log(2 pi)``, the constant of Gaussian log-densities.
LOG_2PI = math.log(2 * math.pi)


def gaussian_log_prob(x: torch.Tensor, loc: torch.Tensor, log_var: torch.Tensor) -> torch.Tensor:
    """Log-density of ``x`` under a diagonal Gaussian, summed over the last dimension."""
    return -0.5 * ((x - loc).pow(2) * torch.exp(-log_var) + log_var + LOG_2PI).sum(-1)


def check_goal_batch(
    goal_features: Any, goal_dim: int, name: str = "goal_features"
) -> torch.Tensor:
    """Validates a training/evaluation set of goal features and returns it as a float tensor.

    Raises:
        ValueError: not a tensor, not ``[n, goal_dim]``, empty, or holding NaN/inf.
    """
    if not isinstance(goal_features, torch.Tensor):
        raise ValueError(f"{name} must be a torch.Tensor, got {type(goal_features).__name__}")
    if goal_features.ndim != 2 or goal_features.shape[-1] != goal_dim:
        raise ValueError(
            f"{name} must have shape [n, {goal_dim}] (goal_dim={goal_dim}), "
            f"got {tuple(goal_features.shape)}"
        )
    if goal_features.shape[0] == 0:
        raise ValueError(f"{name} is empty: there are no states to fit or evaluate on")
    if not goal_features.is_floating_point():
        goal_features = goal_features.float()
    finite = torch.isfinite(goal_features).all(-1)
    if not bool(finite.all()):
        bad = (~finite).nonzero().flatten()
        raise ValueError(
            f"{name} has {bad.numel()} row(s) with NaN/inf values (first rows: {bad[:5].tolist()})"
        )
    return goal_features


class GoalModel(nn.Module, abc.ABC):
    """Maps goal features <-> goal codes.

    Subclasses build their networks in ``__init__`` from plain (serialisable) arguments,
    report those arguments in :attr:`config` and name themselves with :attr:`kind`, so
    :func:`~agrl.modules.save_goal_model` / :func:`~agrl.modules.load_goal_model` can rebuild
    them.

    Args:
        goal_dim: size of the goal features (the env's ``"achieved_goal"``).
        code_dim: size of the code a policy is conditioned on.
        normalize: standardise the goal features with statistics fitted on the training
            data (``False`` keeps raw units, e.g. joint angles in radians).

    Attributes:
        goal_dim: size of the goal features.
        code_dim: size of the code a policy is conditioned on.
        normalizer: the fitted standardisation (buffers in the ``state_dict``).
    """

    kind: ClassVar[str]

    def __init__(self, goal_dim: int, code_dim: int, normalize: bool = True) -> None:
        super().__init__()
        check_positive_int(goal_dim, "goal_dim")
        check_positive_int(code_dim, "code_dim")
        self.goal_dim = int(goal_dim)
        self.code_dim = int(code_dim)
        self.normalizer = Standardizer(
            self.goal_dim, enabled=normalize, in_key=GOAL_KEY, out_key=NORMALIZED_GOAL_KEY
        )

    @property
    @abc.abstractmethod
    def config(self) -> dict[str, Any]:
        """Constructor arguments (plain Python values) that rebuild this model."""

    @property
    @abc.abstractmethod
    def code_spec(self) -> TensorSpec:
        """Spec (shape ``[code_dim]``, kind) of one code, as a policy input."""

    @abc.abstractmethod
    def encode(self, goal_features: torch.Tensor) -> torch.Tensor:
        """Deterministic code of goal features ``[..., goal_dim] -> [..., code_dim]``."""

    @abc.abstractmethod
    def decode_normalized(self, code: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Decoder mean and log-variance of a code, in the normalised space."""

    @abc.abstractmethod
    def sample_prior(self, n: int, generator: torch.Generator | None = None) -> torch.Tensor:
        """``n`` codes from the model's prior, ``[n, code_dim]``."""

    def sample_posterior(
        self, goal_features: torch.Tensor, generator: torch.Generator | None = None
    ) -> torch.Tensor:
        """A code of each of goal features ``[..., goal_dim]`` drawn from the encoder's
        posterior ``q(z|s)``, ``[..., code_dim]``.

        The default is the deterministic :meth:`encode` (a VQ-VAE's code, the identity's
        target); models with a stochastic encoder draw from it.
        """
        return self.encode(goal_features)

    @property
    def device(self) -> torch.device:
        """Device of the model's buffers and parameters."""
        return self.normalizer.loc.device

    @property
    def dtype(self) -> torch.dtype:
        """Floating dtype of the model's buffers and parameters."""
        return self.normalizer.loc.dtype

    @torch.no_grad()
    def fit_statistics(self, goal_features: torch.Tensor) -> None:
        """Fits what the model takes from the data without gradients (the normaliser).

        Args:
            goal_features: ``[n, goal_dim]`` training goal features, finite, ``n >= 1``.
        """
        goal_features = check_goal_batch(goal_features, self.goal_dim)
        self.normalizer.fit(goal_features.to(self.device, self.dtype))

    def normalize(self, goal_features: torch.Tensor) -> torch.Tensor:
        """Goal features -> the model's normalised space (where rewards are computed)."""
        return self.normalizer.normalize(self._input(goal_features, self.goal_dim, "goal_features"))

    def denormalize(self, normalized: torch.Tensor) -> torch.Tensor:
        """Normalised space -> goal features (inverse of :meth:`normalize`)."""
        return self.normalizer.denormalize(self._input(normalized, self.goal_dim, "normalized"))

    def decode(self, code: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Decoder mean and log-variance of a code, in goal-feature units."""
        mean, log_var = self.decode_normalized(code)
        return self.normalizer.denormalize(mean), log_var + 2 * torch.log(self.normalizer.scale)

    def log_prob(self, goal_features: torch.Tensor, code: torch.Tensor) -> torch.Tensor:
        """Log-density of goal features under the decoder's diagonal Gaussian (paper eq. 6).

        Computed in the normalised space, summed over the goal dimensions: ``[...]``.
        """
        mean, log_var = self.decode_normalized(code)
        return gaussian_log_prob(self.normalize(goal_features), mean, log_var)

    def _input(self, x: Any, dim: int, name: str) -> torch.Tensor:
        """``x`` checked to be ``[..., dim]`` on the model's device, cast to its dtype.

        Checks only metadata (no device sync), so it is cheap enough for per-step calls.
        """
        if not isinstance(x, torch.Tensor):
            raise ValueError(f"{name} must be a torch.Tensor, got {type(x).__name__}")
        if x.ndim == 0 or x.shape[-1] != dim:
            raise ValueError(
                f"{name} must have shape [..., {dim}] for this {type(self).__name__}, "
                f"got {tuple(x.shape)}"
            )
        if x.device != self.device:
            raise ValueError(
                f"{name} is on {x.device} but the {type(self).__name__} is on {self.device}; "
                "move one of them (model.to(device))"
            )
        return x.to(self.dtype)


def check_positive_int(value: Any, name: str) -> None:
    """Raises ``ValueError`` naming ``name`` unless ``value`` is an int >= 1."""
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
