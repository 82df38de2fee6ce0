"""VQ-VAE goal model (the paper's discrete ablation) and its loss.

The encoder output is snapped to the nearest of ``num_codes`` codebook vectors; what a
policy sees is the one-hot of that code. Gradients cross the quantisation with the
straight-through estimator; the codebook is learned by the codebook loss, and the encoder is
held near its codes by the commitment loss (van den Oord et al., 2017). Codes that no
training sample selects during an epoch are restarted on encoder outputs of real data, so the
discrete goal space does not shrink to a few codes.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import torch
import torch.nn.functional as F
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.data import OneHot

from agrl.modules import _rng
from agrl.modules.goals.base import (
    NORMALIZED_GOAL_KEY,
    GoalModel,
    check_positive_int,
)
from agrl.modules.goals.gaussian_mlp import (
    build_mlp,
    check_clamp,
    check_hidden_sizes,
    gaussian_decoder,
    network_config,
)
from agrl.modules.goals.loss import GoalModelLoss

Z_E_KEY = "z_e"
CODE_KEY = "code"
Z_Q_KEY = "z_q"


class VectorQuantizer(nn.Module):
    """A codebook of ``num_codes`` vectors of size ``embedding_dim``.

    ``forward(z_e)`` returns the one-hot of the nearest code and the straight-through
    quantised vector (value of the code, gradient of ``z_e``).

    Args:
        num_codes: number of codes ``K``.
        embedding_dim: size of each code vector.
    """

    def __init__(self, num_codes: int, embedding_dim: int) -> None:
        super().__init__()
        self.num_codes = num_codes
        # Small codes near the encoder's initial outputs; dead ones get restarted on data.
        self.codebook = nn.Parameter(
            torch.empty(num_codes, embedding_dim).uniform_(-1 / num_codes, 1 / num_codes)
        )

    def nearest(self, z_e: torch.Tensor) -> torch.Tensor:
        """Index of the nearest code (Euclidean) of each vector ``[..., D] -> [...]``."""
        codebook = self.codebook
        distances = (
            z_e.pow(2).sum(-1, keepdim=True) - 2 * z_e @ codebook.T + codebook.pow(2).sum(-1)
        )
        return distances.argmin(-1)

    def one_hot(self, index: torch.Tensor) -> torch.Tensor:
        """Float one-hot ``[..., num_codes]`` of code indices."""
        return F.one_hot(index, self.num_codes).to(self.codebook.dtype)

    def forward(self, z_e: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        index = self.nearest(z_e)
        z_q = self.codebook[index]
        return self.one_hot(index), z_e + (z_q - z_e).detach()


class VQVAE(GoalModel):
    """VQ-VAE over goal features; a code is the one-hot of a codebook entry.

    The decoder has a mean and a log-variance head, like the Gaussian VAE's, so the
    log-likelihood reward (paper eq. 6) works with either model. The prior is uniform over
    the codes.

    TensorDict modules (wire them with other TorchRL code by their keys):

    - ``normalizer``: ``"achieved_goal"`` -> ``"goal_normalized"``
    - ``encoder``: ``"goal_normalized"`` -> ``"z_e"``
    - ``quantizer``: ``"z_e"`` -> ``"code"`` (one-hot), ``"z_q"`` (straight-through vector)
    - ``decoder``: ``"z_q"`` -> ``"recon_loc"``, ``"recon_log_var"`` (normalised space)

    Calling the model on a tensordict runs the four in that order.

    Args:
        goal_dim: size of the goal features.
        num_codes: codebook size ``K`` (the policy sees a ``K``-dim one-hot).
        embedding_dim: size of each codebook vector.
        hidden_sizes: encoder hidden widths; the decoder uses them reversed.
        activation: a key of :data:`agrl.modules.goals.gaussian_mlp.ACTIVATIONS`.
        decoder_log_var_clamp: optional ``(low, high)`` soft clamp of the decoder
            log-variance (normalised space).
        normalize: standardise the goal features (see :class:`~agrl.modules.GoalModel`).

    Example:
        >>> import torch
        >>> vq = VQVAE(goal_dim=2, num_codes=10, embedding_dim=8, hidden_sizes=[32])
        >>> code = vq.encode(torch.randn(5, 2))
        >>> code.shape, code.sum(-1).tolist()
        (torch.Size([5, 10]), [1.0, 1.0, 1.0, 1.0, 1.0])
        >>> mean, log_var = vq.decode(torch.eye(10))  # the 10 code centres
        >>> mean.shape
        torch.Size([10, 2])
    """

    kind = "vqvae"

    def __init__(
        self,
        goal_dim: int,
        num_codes: int = 10,
        embedding_dim: int = 8,
        hidden_sizes: Sequence[int] = (64, 64),
        activation: str = "relu",
        decoder_log_var_clamp: Sequence[float] | None = (-2.0, 2.0),
        normalize: bool = True,
    ) -> None:
        check_positive_int(num_codes, "num_codes")
        check_positive_int(embedding_dim, "embedding_dim")
        super().__init__(goal_dim, num_codes, normalize)
        self.num_codes = int(num_codes)
        self.embedding_dim = int(embedding_dim)
        self.hidden_sizes = check_hidden_sizes(hidden_sizes)
        self.activation = activation
        self.decoder_log_var_clamp = check_clamp(decoder_log_var_clamp)
        self.encoder = TensorDictModule(
            build_mlp(goal_dim, embedding_dim, self.hidden_sizes, activation),
            in_keys=[NORMALIZED_GOAL_KEY],
            out_keys=[Z_E_KEY],
        )
        self.quantizer = TensorDictModule(
            VectorQuantizer(num_codes, embedding_dim),
            in_keys=[Z_E_KEY],
            out_keys=[CODE_KEY, Z_Q_KEY],
        )
        self.decoder = gaussian_decoder(
            embedding_dim,
            goal_dim,
            self.hidden_sizes,
            activation,
            self.decoder_log_var_clamp,
            in_key=Z_Q_KEY,
        )

    @property
    def config(self) -> dict[str, Any]:
        return {
            "goal_dim": self.goal_dim,
            "num_codes": self.num_codes,
            "embedding_dim": self.embedding_dim,
            **network_config(self),
        }

    @property
    def codebook(self) -> torch.Tensor:
        """The code vectors ``[num_codes, embedding_dim]``."""
        return self.quantizer.module.codebook

    @property
    def code_spec(self) -> OneHot:
        return OneHot(n=self.num_codes, device=self.device, dtype=self.dtype)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        for module in (self.normalizer, self.encoder, self.quantizer, self.decoder):
            tensordict = module(tensordict)
        return tensordict

    def code_index(self, goal_features: torch.Tensor) -> torch.Tensor:
        """Index of the nearest code of goal features: ``[..., goal_dim] -> [...]``."""
        return self.quantizer.module.nearest(self.encoder.module(self.normalize(goal_features)))

    def encode(self, goal_features: torch.Tensor) -> torch.Tensor:
        return self.quantizer.module.one_hot(self.code_index(goal_features))

    def decode_normalized(self, code: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        # A product with the codebook (not an index lookup) also decodes soft codes.
        z_q = self._input(code, self.num_codes, "code") @ self.codebook
        return self.decoder.module(z_q)

    def sample_prior(self, n: int, generator: torch.Generator | None = None) -> torch.Tensor:
        index = _rng.randint(self.num_codes, (int(n),), generator=generator, device=self.device)
        return self.quantizer.module.one_hot(index)


class VQVAELoss(GoalModelLoss):
    """Loss of a :class:`VQVAE`: reconstruction + codebook + ``commitment`` * commitment.

    Per sample, ``codebook = ||sg(z_e) - e||^2`` moves the chosen code ``e`` to the encoder
    output and ``commitment = ||z_e - sg(e)||^2`` keeps the encoder near its code (both
    averaged over the batch). While training it counts how often each code is chosen; at
    each epoch end (:meth:`on_epoch_end`), codes chosen by no sample are moved onto encoder
    outputs of the epoch's last batch (``restart_dead_codes``).

    Terms: ``loss_reconstruction``, ``loss_codebook``, ``loss_commitment`` (already
    weighted) and ``perplexity`` (``exp`` of the entropy of the batch's code usage; a
    diagnostic, ``num_codes`` when all codes are used evenly).

    Args:
        model: the VQ-VAE to train.
        commitment: weight of the commitment term.
        reconstruction: ``"gaussian_nll"`` or ``"mse"`` (see :class:`GoalModelLoss`).
        reduction: ``"mean"`` or ``"sum"`` over the batch (see :class:`GoalModelLoss`).
        restart_dead_codes: restart unused codes at each epoch end.

    Example:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> vq = VQVAE(goal_dim=2, hidden_sizes=[16])
        >>> loss = VQVAELoss(vq)
        >>> terms = loss(TensorDict(achieved_goal=torch.randn(32, 2), batch_size=[32]))
        >>> sorted(terms.keys())
        ['loss_codebook', 'loss_commitment', 'loss_reconstruction', 'perplexity']
    """

    def __init__(
        self,
        model: VQVAE,
        *,
        commitment: float = 0.25,
        reconstruction: str = "gaussian_nll",
        reduction: str = "mean",
        restart_dead_codes: bool = True,
    ) -> None:
        if not isinstance(model, VQVAE):
            raise ValueError(f"VQVAELoss needs a VQVAE, got {type(model).__name__}")
        if not commitment >= 0:
            raise ValueError(f"commitment must be >= 0, got {commitment!r}")
        super().__init__(model, reconstruction=reconstruction, reduction=reduction)
        self.commitment = float(commitment)
        self.restart_dead_codes = bool(restart_dead_codes)
        self.register_buffer("code_usage", torch.zeros(model.num_codes, dtype=torch.long))
        self._restart_candidates: torch.Tensor | None = None

    @property
    def term_names(self) -> tuple[str, ...]:
        return ("loss_reconstruction", "loss_codebook", "loss_commitment", "perplexity")

    def loss_terms(
        self, goal_normalized: torch.Tensor, generator: torch.Generator | None = None
    ) -> dict[str, torch.Tensor]:
        quantizer = self.model.quantizer.module
        z_e = self.model.encoder.module(goal_normalized)
        index = quantizer.nearest(z_e)
        code = quantizer.codebook[index]
        loc, log_var = self.model.decoder.module(z_e + (code - z_e).detach())
        counts = torch.bincount(index.detach().flatten(), minlength=quantizer.num_codes)
        if self.training:
            self.code_usage += counts
            self._restart_candidates = z_e.detach()
        usage = counts / counts.sum()
        return {
            "loss_reconstruction": self._reconstruction(goal_normalized, loc, log_var),
            "loss_codebook": (z_e.detach() - code).pow(2).sum(-1).mean(),
            "loss_commitment": self.commitment * (z_e - code.detach()).pow(2).sum(-1).mean(),
            "perplexity": torch.exp(-(usage * torch.log(usage.clamp_min(1e-12))).sum()),
        }

    @torch.no_grad()
    def on_epoch_end(self, generator: torch.Generator | None = None) -> dict[str, float]:
        """Restarts the codes unused since the last call; reports ``codes_used``/``restarted``."""
        dead = (self.code_usage == 0).nonzero().flatten()
        used = self.model.num_codes - dead.numel()
        restarted = 0
        candidates = self._restart_candidates
        if self.restart_dead_codes and dead.numel() and candidates is not None:
            if candidates.shape[0] >= dead.numel():
                rows = _rng.randperm(
                    candidates.shape[0], generator=generator, device=candidates.device
                )[: dead.numel()]
            else:
                rows = _rng.randint(
                    candidates.shape[0],
                    (dead.numel(),),
                    generator=generator,
                    device=candidates.device,
                )
            self.model.codebook[dead] = candidates[rows]
            restarted = dead.numel()
        self.code_usage.zero_()
        return {"codes_used": float(used), "codes_restarted": float(restarted)}
