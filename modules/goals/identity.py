"""Identity goal model: the raw-goal ("joint") baseline, where the code is the goal itself."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import torch
from torchrl.data import Bounded

from agrl.modules import _rng
from agrl.modules.goals.base import GoalModel, check_goal_batch


class IdentityGoalModel(GoalModel):
    """Code = the goal features; prior = uniform over a box in goal-feature units.

    The box is given (``low``/``high``, e.g. the env's goal bounds) or, when both are
    ``None``, fitted by :meth:`fit_statistics` as the bounding box of the training goal
    features. Decoding returns the code in the normalised space with a constant
    log-variance ``log_var``, so the log-likelihood reward (paper eq. 6) is a scaled
    negative squared distance for this baseline.

    Args:
        goal_dim: size of the goal features (and of the code).
        low: lower corner of the prior box, ``[goal_dim]``, or ``None`` to fit it on data.
        high: upper corner of the prior box, ``[goal_dim]``, or ``None`` to fit it on data.
        log_var: decoder log-variance in the normalised space.
        normalize: standardise the goal features (see :class:`~agrl.modules.GoalModel`).

    Example:
        >>> import torch
        >>> model = IdentityGoalModel(2, low=[0.0, 0.0], high=[600.0, 600.0])
        >>> goals = model.sample_prior(3, torch.Generator().manual_seed(0))
        >>> bool((model.encode(goals) == goals).all()), bool(model.code_spec.is_in(goals[0]))
        (True, True)
    """

    kind = "joint"

    def __init__(
        self,
        goal_dim: int,
        low: Sequence[float] | None = None,
        high: Sequence[float] | None = None,
        log_var: float = 0.0,
        normalize: bool = True,
    ) -> None:
        super().__init__(goal_dim, goal_dim, normalize)
        if (low is None) != (high is None):
            raise ValueError("give both low and high for the prior box, or neither (fit on data)")
        self.box_given = low is not None
        self.log_var = float(log_var)
        self.register_buffer("low", torch.zeros(self.goal_dim))
        self.register_buffer("high", torch.zeros(self.goal_dim))
        self.register_buffer("box_set", torch.tensor(False))
        if self.box_given:
            low_vector = _as_vector(low, self.goal_dim, "low")
            self._set_box(low_vector, _as_vector(high, self.goal_dim, "high"))

    @property
    def config(self) -> dict[str, Any]:
        given = self.box_given
        return {
            "goal_dim": self.goal_dim,
            "low": self.low.tolist() if given else None,
            "high": self.high.tolist() if given else None,
            "log_var": self.log_var,
            "normalize": self.normalizer.enabled,
        }

    @property
    def code_spec(self) -> Bounded:
        self._require_box()
        return Bounded(
            low=self.low,
            high=self.high,
            shape=(self.goal_dim,),
            device=self.device,
            dtype=self.dtype,
        )

    @torch.no_grad()
    def fit_statistics(self, goal_features: torch.Tensor) -> None:
        """Fits the normaliser and, unless the box was given, the box (data bounding box)."""
        super().fit_statistics(goal_features)
        if not self.box_given:
            goal_features = check_goal_batch(goal_features, self.goal_dim).to(self.low)
            self._set_box(goal_features.min(0).values, goal_features.max(0).values)

    def encode(self, goal_features: torch.Tensor) -> torch.Tensor:
        return self._input(goal_features, self.goal_dim, "goal_features")

    def decode_normalized(self, code: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        mean = self.normalize(self._input(code, self.goal_dim, "code"))
        return mean, torch.full_like(mean, self.log_var)

    def sample_prior(self, n: int, generator: torch.Generator | None = None) -> torch.Tensor:
        self._require_box()
        u = _rng.rand((int(n), self.goal_dim), generator=generator, device=self.device)
        return self.low + (self.high - self.low) * u.to(self.dtype)

    def _set_box(self, low: torch.Tensor, high: torch.Tensor) -> None:
        if not bool((low <= high).all()):
            raise ValueError(
                f"prior box needs low <= high, got low={low.tolist()}, high={high.tolist()}"
            )
        self.low.copy_(low)
        self.high.copy_(high)
        self.box_set.fill_(True)

    def _require_box(self) -> None:
        if not bool(self.box_set):
            raise ValueError(
                "IdentityGoalModel has no prior box: pass low/high, or call fit_statistics "
                "(fit_goal_model does) on the training goal features"
            )


def _as_vector(values: Sequence[float], dim: int, name: str) -> torch.Tensor:
    vector = torch.as_tensor(values, dtype=torch.float32).flatten()
    if vector.numel() != dim or not bool(torch.isfinite(vector).all()):
        raise ValueError(f"{name} must be {dim} finite numbers, got {values!r}")
    return vector
