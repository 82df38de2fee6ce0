"""Goal-model kinds by name, and their construction from a ``goal_space`` config."""

from __future__ import annotations

import inspect
from collections.abc import Mapping, Sequence
from typing import Any

from agrl.modules.goals.base import GoalModel
from agrl.modules.goals.identity import IdentityGoalModel
from agrl.modules.goals.loss import GoalModelLoss
from agrl.modules.goals.vae import GaussianVAE, VAELoss
from agrl.modules.goals.vqvae import VQVAE, VQVAELoss

#: ``kind`` -> goal-model class (``kind`` is also each class's ``kind`` attribute).
GOAL_MODEL_KINDS: dict[str, type[GoalModel]] = {
    cls.kind: cls for cls in (GaussianVAE, VQVAE, IdentityGoalModel)
}
#: ``kind`` -> loss class; kinds without one (the identity) have nothing to train.
GOAL_MODEL_LOSSES: dict[str, type[GoalModelLoss]] = {"vae": VAELoss, "vqvae": VQVAELoss}


def goal_model_class(kind: Any) -> type[GoalModel]:
    """The class of a goal-model ``kind``; ``ValueError`` naming the known kinds otherwise."""
    if kind not in GOAL_MODEL_KINDS:
        raise ValueError(f"unknown goal-model kind {kind!r}; known: {sorted(GOAL_MODEL_KINDS)}")
    return GOAL_MODEL_KINDS[kind]


def construct(cls: type, kwargs: Mapping[str, Any], *args: Any, what: str) -> Any:
    """``cls(*args, **kwargs)``, with unknown or missing arguments reported as ``ValueError``."""
    params = inspect.signature(cls.__init__).parameters
    unknown = sorted(set(kwargs) - set(params))
    if unknown:
        accepted = sorted(p for p in params if p != "self" and p not in ("goal_dim", "model"))
        raise ValueError(f"unknown {what} option(s) {unknown}; accepted: {accepted}")
    return cls(*args, **_plain(kwargs))


def build_goal_model(
    cfg: Mapping[str, Any], goal_dim: int
) -> tuple[GoalModel, GoalModelLoss | None]:
    """A goal model and its loss from a ``goal_space`` config (``agrl/conf/goal_space``).

    Args:
        cfg: ``{"kind": "vae"|"vqvae"|"joint", "model": {...}, "loss": {...}}``: ``model``
            holds the model's constructor arguments but ``goal_dim``, ``loss`` the loss's
            (absent for ``joint``). Other top-level entries (``train``) are ignored here:
            they are :func:`~agrl.modules.fit_goal_model`'s keyword arguments.
        goal_dim: size of the env's goal features.

    Returns:
        ``(model, loss)``; ``loss`` is ``None`` for a model with nothing to train.

    Example:
        >>> cfg = {"kind": "vae", "model": {"latent_dim": 2}, "loss": {"beta": 10.0}}
        >>> model, loss = build_goal_model(cfg, goal_dim=2)
        >>> type(model).__name__, type(loss).__name__
        ('GaussianVAE', 'VAELoss')
    """
    kind = cfg.get("kind")
    cls = goal_model_class(kind)
    model = construct(cls, cfg.get("model") or {}, goal_dim, what=f"{kind} model")
    loss_cfg = cfg.get("loss") or {}
    if kind not in GOAL_MODEL_LOSSES:
        if loss_cfg:
            raise ValueError(f"goal-model kind {kind!r} has no loss, got loss options {loss_cfg}")
        return model, None
    return model, construct(GOAL_MODEL_LOSSES[kind], loss_cfg, model, what=f"{kind} loss")


def _plain(value: Any) -> Any:
    """Nested mappings/sequences (e.g. an OmegaConf config) as plain dicts and lists."""
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, Sequence) and not isinstance(value, str):
        return [_plain(v) for v in value]
    return value
