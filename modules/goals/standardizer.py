"""Per-dimension standardisation fitted on training data and stored with the model."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from tensordict.utils import NestedKey

# A dimension whose spread is below this is constant in the data: dividing by its spread
# would blow up, so it is only centred.
_MIN_SCALE = 1e-8


class Standardizer(TensorDictModuleBase):
    """``(x - loc) / scale`` per dimension, with ``loc``/``scale`` fitted on data.

    ``loc`` and ``scale`` are buffers, so they travel with the model's ``state_dict`` and
    device. Before :meth:`fit` (and always when ``enabled=False``, e.g. for joint angles
    already in radians) it is the identity.

    TensorDict keys: reads ``in_key`` (default ``"achieved_goal"``) and writes ``out_key``
    (default ``"goal_normalized"``).

    Args:
        dim: size of the last dimension of the data.
        enabled: if ``False``, :meth:`fit` keeps the identity (``loc=0``, ``scale=1``).
        in_key: key of the raw features in a tensordict.
        out_key: key the normalised features are written to.

    Example:
        >>> import torch
        >>> norm = Standardizer(2)
        >>> norm.fit(torch.tensor([[0.0, 10.0], [2.0, 30.0]]))
        >>> norm.normalize(torch.tensor([[1.0, 20.0]]))
        tensor([[0., 0.]])
    """

    def __init__(
        self,
        dim: int,
        *,
        enabled: bool = True,
        in_key: NestedKey = "achieved_goal",
        out_key: NestedKey = "goal_normalized",
    ) -> None:
        super().__init__()
        self.dim = int(dim)
        self.enabled = bool(enabled)
        self.in_keys = [in_key]
        self.out_keys = [out_key]
        self.register_buffer("loc", torch.zeros(self.dim))
        self.register_buffer("scale", torch.ones(self.dim))
        self.register_buffer("fitted", torch.tensor(False))

    @torch.no_grad()
    def fit(self, data: torch.Tensor) -> None:
        """Sets ``loc``/``scale`` to the mean/std of ``data`` ``[n, dim]`` (population std)."""
        if self.enabled:
            data = data.to(self.loc)
            self.loc.copy_(data.mean(0))
            std = data.std(0, correction=0)
            self.scale.copy_(torch.where(std > _MIN_SCALE, std, torch.ones_like(std)))
        self.fitted.fill_(True)

    def normalize(self, x: torch.Tensor) -> torch.Tensor:
        """Raw features ``[..., dim]`` -> normalised features."""
        return (x - self.loc) / self.scale

    def denormalize(self, y: torch.Tensor) -> torch.Tensor:
        """Normalised features ``[..., dim]`` -> raw features."""
        return y * self.scale + self.loc

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        tensordict.set(self.out_keys[0], self.normalize(tensordict.get(self.in_keys[0])))
        return tensordict
