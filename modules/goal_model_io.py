"""Saving and loading goal models (``goal_model.pt``), loadable with ``weights_only=True``."""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

import torch

from agrl.modules.goal_model import GoalModel
from agrl.modules.goal_model_registry import GOAL_MODEL_KINDS, construct

_FORMAT = "agrl.goal_model"
_VERSION = 1


def save_goal_model(model: GoalModel, path: str | os.PathLike) -> Path:
    """Writes ``model`` (kind, constructor config, ``state_dict`` with the normaliser) to ``path``.

    The file holds only tensors and plain Python values, so it loads with
    ``torch.load(path, weights_only=True)``. It is written to a temporary file in the same
    folder and then renamed over ``path``, so a crash never leaves a half-written model.

    Args:
        model: any :class:`~agrl.modules.GoalModel` from :data:`GOAL_MODEL_KINDS`.
        path: destination file; missing parent folders are created.

    Returns:
        the path written.
    """
    if not isinstance(model, GoalModel) or GOAL_MODEL_KINDS.get(model.kind) is not type(model):
        raise ValueError(
            f"can only save the goal models {sorted(GOAL_MODEL_KINDS)}, got {type(model).__name__}"
        )
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = {
        "format": _FORMAT,
        "version": _VERSION,
        "kind": model.kind,
        "config": model.config,
        "state_dict": model.state_dict(),
    }
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            torch.save(payload, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    return path


def load_goal_model(path: str | os.PathLike, device: str | torch.device = "cpu") -> GoalModel:
    """Rebuilds a goal model written by :func:`save_goal_model`.

    Args:
        path: the file (e.g. ``run_dir / "goal_model.pt"``).
        device: where to put the model.

    Returns:
        the model, in eval mode.

    Raises:
        FileNotFoundError: no file at ``path``.
        ValueError: the file is corrupt, foreign, or does not rebuild a goal model; the
            message names ``path``.

    Example:
        >>> import tempfile, torch
        >>> from agrl.modules import GaussianVAE
        >>> vae = GaussianVAE(goal_dim=2)
        >>> with tempfile.TemporaryDirectory() as d:
        ...     again = load_goal_model(save_goal_model(vae, f"{d}/goal_model.pt"))
        >>> code = torch.zeros(1, 2)
        >>> bool((again.decode(code)[0] == vae.decode(code)[0]).all())
        True
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no goal model file at {path}")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:
        raise ValueError(f"{path} is not a readable goal model file: {err}") from err
    if not isinstance(payload, dict) or payload.get("format") != _FORMAT:
        raise ValueError(f"{path} is not an agrl goal model file (written by save_goal_model)")
    if payload.get("version") != _VERSION:
        raise ValueError(
            f"{path} has goal model format version {payload.get('version')!r}; "
            f"this agrl reads version {_VERSION}"
        )
    kind = payload.get("kind")
    if kind not in GOAL_MODEL_KINDS:
        raise ValueError(f"{path} holds an unknown goal-model kind {kind!r}")
    config = dict(payload.get("config") or {})
    try:
        model = construct(GOAL_MODEL_KINDS[kind], config, what=f"{kind} model")
        model.load_state_dict(payload["state_dict"])
    except (KeyError, TypeError, ValueError, RuntimeError) as err:
        raise ValueError(f"{path}: the stored {kind!r} goal model does not rebuild: {err}") from err
    return model.to(device).eval()
