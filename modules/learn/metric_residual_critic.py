"""A goal-conditioned Q critic built as a distance: the Metric Residual Network.

The value of reaching a goal is a (negated, discounted) distance, and distances obey the
triangle inequality: going from ``s`` to ``g`` through ``w`` costs at least as much as
going straight. A plain MLP critic has to learn that from data; a quasimetric critic has it
by construction, which makes values learned for near goals carry over to far ones. The
Metric Residual Network (Liu, Feng, Stone and Liu, "Metric Residual Networks for Sample
Efficient Goal-Conditioned Reinforcement Learning", AAAI 2023) embeds the state-action
pair and the goal into one space and adds a symmetric metric to an asymmetric residual:

``Q(s, a, g) = b - ||h(x) - h(y)|| - max_i relu(r(x) - r(y))_i``, with ``x = phi(s, a)`` and
``y = psi(g)``.

``b`` is a learned offset (an addition here): the MRN's ``Q <= 0`` suits rewards of at most
zero, and the offset lets the same head fit rewards that are positive (the ``exp`` reward).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn
from torchrl.modules import MLP

NORM_EPS = 1e-8  # inside the square root: the norm's gradient stays finite at zero


class MetricResidualCritic(nn.Module):
    """``Q(s, a, g)`` as an offset minus a quasimetric between embeddings of ``(s, a)`` and ``g``.

    Args:
        observation_dim: size of the observation.
        goal_dim: size of the goal input.
        action_dim: size of the action.
        hidden: hidden widths of the two encoders ``phi`` and ``psi``.
        embedding_dim: size of the embeddings and of the metric and residual heads.
        activation: hidden-layer activation class.
        device: device of the parameters.

    Example:
        >>> import torch
        >>> critic = MetricResidualCritic(4, 2, 2, hidden=(32, 32), embedding_dim=8)
        >>> critic(torch.randn(5, 4), torch.randn(5, 2), torch.randn(5, 2)).shape
        torch.Size([5, 1])
    """

    def __init__(
        self,
        observation_dim: int,
        goal_dim: int,
        action_dim: int,
        hidden: Sequence[int] = (256, 256),
        embedding_dim: int = 16,
        *,
        activation: type[nn.Module] = nn.ReLU,
        device: torch.device | str | None = None,
    ) -> None:
        super().__init__()
        if embedding_dim < 1:
            raise ValueError(f"embedding_dim must be >= 1, got {embedding_dim!r}")

        def mlp(inputs: int, cells: Sequence[int]) -> MLP:
            return MLP(
                in_features=inputs,
                out_features=embedding_dim,
                num_cells=list(cells),
                activation_class=activation,
                device=device,
            )

        self.state_action_encoder = mlp(observation_dim + action_dim, hidden)
        self.goal_encoder = mlp(goal_dim, hidden)
        self.metric_head = mlp(embedding_dim, [embedding_dim])
        self.residual_head = mlp(embedding_dim, [embedding_dim])
        self.offset = nn.Parameter(torch.zeros(1, device=device))

    def distance(self, x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        """The quasimetric ``d(x, y) >= 0`` between embeddings, ``[..., 1]``."""
        metric = (self.metric_head(x) - self.metric_head(y)).pow(2).sum(-1, keepdim=True)
        residual = torch.relu(self.residual_head(x) - self.residual_head(y))
        return (metric + NORM_EPS).sqrt() + residual.amax(-1, keepdim=True)

    def forward(
        self, observation: torch.Tensor, goal: torch.Tensor, action: torch.Tensor
    ) -> torch.Tensor:
        x = self.state_action_encoder(torch.cat((observation, action), -1))
        y = self.goal_encoder(goal)
        return self.offset - self.distance(x, y)
