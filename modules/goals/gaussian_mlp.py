"""The MLP trunks shared by the goal models' encoders and decoders."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import torch
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.modules import MLP

from agrl.modules.goals.base import RECON_LOC_KEY, RECON_LOG_VAR_KEY

#: Activation names accepted in configs (elementwise, no required arguments).
ACTIVATIONS: dict[str, type[nn.Module]] = {
    "relu": nn.ReLU,
    "elu": nn.ELU,
    "leaky_relu": nn.LeakyReLU,
    "selu": nn.SELU,
    "silu": nn.SiLU,
    "gelu": nn.GELU,
    "mish": nn.Mish,
    "tanh": nn.Tanh,
    "softplus": nn.Softplus,
}


def check_hidden_sizes(hidden_sizes: Sequence[int]) -> tuple[int, ...]:
    """``hidden_sizes`` as a tuple of positive ints (a config may hold a list)."""
    sizes = tuple(hidden_sizes)
    if not sizes or any(isinstance(h, bool) or not isinstance(h, int) or h < 1 for h in sizes):
        raise ValueError(f"hidden_sizes must be a non-empty list of positive ints, got {sizes!r}")
    return sizes


def build_mlp(
    in_features: int, out_features: int, hidden_sizes: Sequence[int], activation: str
) -> MLP:
    """A torchrl :class:`~torchrl.modules.MLP` with a linear last layer."""
    if activation not in ACTIVATIONS:
        raise ValueError(f"activation must be one of {sorted(ACTIVATIONS)}, got {activation!r}")
    return MLP(
        in_features=in_features,
        out_features=out_features,
        num_cells=list(check_hidden_sizes(hidden_sizes)),
        activation_class=ACTIVATIONS[activation],
    )


def soft_clamp(x: torch.Tensor, low: float, high: float) -> torch.Tensor:
    """Smoothly bounds ``x`` to ``[low, high]``, with slope 1 at the centre of the range.

    Unlike a hard clamp it keeps a gradient near the bounds, so a saturated log-variance can
    still move back; a tanh (rather than a pair of softplus) never overshoots the bounds.
    """
    centre, half = (high + low) / 2, (high - low) / 2
    return centre + half * torch.tanh((x - centre) / half)


def check_clamp(log_var_clamp: Sequence[float] | None) -> tuple[float, float] | None:
    """``log_var_clamp`` as ``(low, high)`` floats with ``low < high``, or ``None``."""
    if log_var_clamp is None:
        return None
    bounds = tuple(float(b) for b in log_var_clamp)
    if len(bounds) != 2 or not bounds[0] < bounds[1]:
        raise ValueError(f"log_var_clamp must be [low, high] with low < high, got {bounds!r}")
    return bounds  # type: ignore[return-value]


class GaussianMLP(nn.Module):
    """MLP with a mean head and a log-variance head: ``x -> (mean, log_var)``.

    Both heads are one fused linear layer of width ``2 * out_features`` (one matmul instead
    of two, same function), split into the mean and log-variance halves.

    Args:
        in_features: input size.
        out_features: size of the mean (and of the log-variance).
        hidden_sizes: widths of the hidden layers.
        activation: a key of :data:`ACTIVATIONS`.
        log_var_clamp: optional ``(low, high)``: soft-clamps the log-variance to that range.

    Example:
        >>> import torch
        >>> net = GaussianMLP(2, 3, [16], "relu", log_var_clamp=(-2.0, 2.0))
        >>> mean, log_var = net(torch.zeros(5, 2))
        >>> mean.shape, bool(log_var.abs().max() < 2)
        (torch.Size([5, 3]), True)
    """

    def __init__(
        self,
        in_features: int,
        out_features: int,
        hidden_sizes: Sequence[int],
        activation: str,
        log_var_clamp: Sequence[float] | None = None,
    ) -> None:
        super().__init__()
        self.out_features = out_features
        self.log_var_clamp = check_clamp(log_var_clamp)
        self.net = build_mlp(in_features, 2 * out_features, hidden_sizes, activation)

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        mean, log_var = self.net(x).chunk(2, dim=-1)
        if self.log_var_clamp is not None:
            log_var = soft_clamp(log_var, *self.log_var_clamp)
        return mean, log_var


def gaussian_decoder(
    code_features: int,
    goal_dim: int,
    hidden_sizes: Sequence[int],
    activation: str,
    log_var_clamp: Sequence[float] | None,
    in_key: str,
) -> TensorDictModule:
    """The decoder q(s | code) of the VAE and the VQ-VAE: the encoder's hidden sizes
    reversed, a mean and a log-variance head, writing ``recon_loc`` and ``recon_log_var``."""
    return TensorDictModule(
        GaussianMLP(code_features, goal_dim, tuple(hidden_sizes)[::-1], activation, log_var_clamp),
        in_keys=[in_key],
        out_keys=[RECON_LOC_KEY, RECON_LOG_VAR_KEY],
    )


def network_config(model: Any) -> dict[str, Any]:
    """The constructor options the VAE and the VQ-VAE share, for saving."""
    clamp = model.decoder_log_var_clamp
    return {
        "hidden_sizes": list(model.hidden_sizes),
        "activation": model.activation,
        "decoder_log_var_clamp": None if clamp is None else list(clamp),
        "normalize": model.normalizer.enabled,
    }
