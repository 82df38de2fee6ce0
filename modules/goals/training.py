"""The training loop of the goal models (discovery stage), reusable outside the stage runner."""

from __future__ import annotations

import functools
import math
import operator
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import torch

from agrl.modules import _rng
from agrl.modules.goals.base import GoalModel, check_goal_batch, check_positive_int
from agrl.modules.goals.loss import GoalModelLoss


@dataclass(frozen=True)
class EpochMetrics:
    """What one training epoch reports.

    Attributes:
        epoch: index of the epoch, from 0.
        loss: the epoch's mean over batches of the total loss (sum of the ``loss_*`` terms).
        terms: the epoch's mean over batches of each term the loss returns.
        extra: metrics of the loss's epoch-end hook (e.g. the VQ-VAE's ``codes_used``).
        samples: training samples seen in the epoch.
        seconds: wall time of the epoch.
    """

    epoch: int
    loss: float
    terms: dict[str, float]
    extra: dict[str, float] = field(default_factory=dict)
    samples: int = 0
    seconds: float = 0.0

    @property
    def samples_per_second(self) -> float:
        """Training throughput of the epoch."""
        return self.samples / self.seconds if self.seconds > 0 else math.inf


def fit_goal_model(
    model: GoalModel,
    loss_module: GoalModelLoss | None,
    goal_features: torch.Tensor,
    *,
    epochs: int,
    batch_size: int = 1024,
    lr: float = 1e-4,
    generator: torch.Generator | None = None,
    callback: Callable[[EpochMetrics], None] | None = None,
) -> list[EpochMetrics]:
    """Fits the model's data statistics, then trains it with Adam (no weight decay).

    The statistics (normaliser, the identity model's box) are refitted on every call, so
    continue training a model only on the data it was first fitted on.

    Each epoch visits the data once in a random order drawn from ``generator``, in batches
    of ``batch_size`` (the last one smaller). The data is normalised once, up front, and
    the loop works on plain tensors: the loss module's :meth:`~GoalModelLoss.loss_terms`
    rather than its TensorDict ``forward``, so the cost per batch is the network's.

    Args:
        model: the goal model; it stays on its device, the data and the loss are moved there.
        loss_module: the model's loss (e.g. :class:`~agrl.modules.VAELoss`); may be ``None``
            when ``epochs == 0`` (the identity model has nothing to train).
        goal_features: ``[n, goal_dim]`` training goal features (e.g. the archive's
            ``achieved_goal``), finite, ``n >= 1``.
        epochs: passes over the data; ``0`` only fits the statistics (normaliser, box).
        batch_size: samples per optimiser step.
        lr: Adam learning rate.
        generator: makes the run reproducible (shuffling, latent noise, code restarts);
            ``None`` uses torch's global RNG. Parameter initialisation happens when the
            model is built, with torch's global RNG: seed that with ``torch.manual_seed``.
        callback: called with each epoch's :class:`EpochMetrics` (e.g. to advance a tqdm
            bar or log a CSV row).

    Returns:
        one :class:`EpochMetrics` per epoch.

    Raises:
        ValueError: bad data (NaN/inf, empty, wrong shape), bad settings, a loss built for
            another model, or a loss that became NaN/inf (divergence; lower ``lr``).

    Example:
        >>> import torch
        >>> from agrl.modules import GaussianVAE, VAELoss
        >>> goals = torch.rand(256, 2) * 600
        >>> vae = GaussianVAE(goal_dim=2, latent_dim=2)
        >>> history = fit_goal_model(vae, VAELoss(vae, beta=10.0), goals, epochs=3,
        ...                          batch_size=128, lr=1e-3,
        ...                          generator=torch.Generator().manual_seed(0))
        >>> len(history), history[-1].samples
        (3, 256)
    """
    if isinstance(epochs, bool) or not isinstance(epochs, int) or epochs < 0:
        raise ValueError(f"epochs must be an integer >= 0, got {epochs!r}")
    check_positive_int(batch_size, "batch_size")
    if not (isinstance(lr, (int, float)) and math.isfinite(lr) and lr > 0):
        raise ValueError(f"lr must be a positive number, got {lr!r}")
    goal_features = check_goal_batch(goal_features, model.goal_dim)
    model.fit_statistics(goal_features)
    if epochs == 0:
        return []
    if loss_module is None:
        raise ValueError(f"training {type(model).__name__} for {epochs} epochs needs a loss_module")
    if loss_module.model is not model:
        raise ValueError("loss_module was built for another model than the one passed")
    params = [p for p in loss_module.parameters() if p.requires_grad]
    if not params:
        raise ValueError(f"{type(model).__name__} has no trainable parameters: use epochs=0")

    device = model.device
    # A loss built before ``model.to(device)`` keeps its own buffers (the VQ-VAE's code
    # usage counts) where it was built.
    loss_module.to(device)
    with torch.no_grad():
        data = model.normalize(goal_features.to(device))
    n = data.shape[0]
    # Per-batch noise is drawn straight on the model's device; the permutations stay on
    # the caller's generator.
    batch_generator = _rng.generator_on(device, generator)
    optimizer = torch.optim.Adam(params, lr=lr)
    names = loss_module.term_names
    loss_names = [name for name in names if name.startswith("loss_")]
    history: list[EpochMetrics] = []
    loss_module.train()
    try:
        for epoch in range(epochs):
            start = time.perf_counter()
            order = _rng.randperm(n, generator=generator, device=device)
            records = []
            for batch in data[order].split(batch_size):
                terms = loss_module.loss_terms(batch, generator=batch_generator)
                loss = functools.reduce(operator.add, [terms[name] for name in loss_names])
                optimizer.zero_grad(set_to_none=True)
                loss.backward()
                optimizer.step()
                records.append([loss.detach(), *(terms[name].detach() for name in names)])
            # Stacked once per epoch: a single host sync, no per-batch bookkeeping ops.
            means = torch.stack([torch.stack(r) for r in records]).mean(0).tolist()
            if not math.isfinite(means[0]):
                raise ValueError(
                    f"training diverged at epoch {epoch}: the loss is {means[0]}; "
                    f"lower lr (now {lr}) or check the data"
                )
            extra = loss_module.on_epoch_end(generator=batch_generator)
            metrics = EpochMetrics(
                epoch=epoch,
                loss=means[0],
                terms=dict(zip(names, means[1:], strict=True)),
                extra=extra,
                samples=n,
                seconds=time.perf_counter() - start,
            )
            history.append(metrics)
            if callback is not None:
                callback(metrics)
    finally:
        loss_module.eval()
    return history
