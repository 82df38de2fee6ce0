"""Saving and loading goal models (``goal_model.pt``), loadable with ``weights_only=True``.

The file carries a SHA-256 of its contents (kind, config and every ``state_dict`` tensor),
checked on load: torch's reader does not verify its zip checksums, so a damaged byte in a
weight would otherwise load silently as a different model.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import tempfile
import warnings
from pathlib import Path
from typing import Any

import torch

from agrl.modules.goals.base import GoalModel
from agrl.modules.goals.registry import GOAL_MODEL_KINDS, construct

_FORMAT = "agrl.goal_model"
_VERSION = 1


def save_goal_model(model: GoalModel, path: str | os.PathLike) -> Path:
    """Writes ``model`` (kind, constructor config, ``state_dict`` with the normaliser) to ``path``.

    The file holds only tensors and plain Python values, so it loads with
    ``torch.load(path, weights_only=True)``; its ``"sha256"`` entry is a checksum of the
    kind, config and state, which :func:`load_goal_model` verifies. It is written to a
    temporary file in the same folder and then renamed over ``path``, so a crash never
    leaves a half-written model.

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
    payload["sha256"] = _content_sha256(payload)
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
    except Exception as err:  # zip, pickle and torch errors of many kinds
        raise ValueError(
            f"{path} is not a readable goal model file (truncated, corrupted or foreign): "
            f"{_load_failure(err)}"
        ) from err
    if not isinstance(payload, dict) or payload.get("format") != _FORMAT:
        raise ValueError(f"{path} is not an agrl goal model file (written by save_goal_model)")
    if payload.get("version") != _VERSION:
        raise ValueError(
            f"{path} has goal model format version {payload.get('version')!r}; "
            f"this agrl reads version {_VERSION}"
        )
    _verify(payload, path)
    kind = payload.get("kind")
    if not isinstance(kind, str) or kind not in GOAL_MODEL_KINDS:
        raise ValueError(f"{path} holds an unknown goal-model kind {kind!r}")
    try:
        config = dict(payload.get("config") or {})
        model = construct(GOAL_MODEL_KINDS[kind], config, what=f"{kind} model")
        model.load_state_dict(payload["state_dict"])
    except (KeyError, TypeError, ValueError, RuntimeError) as err:
        raise ValueError(
            f"{path}: the stored {kind!r} goal model does not rebuild: {_one_line(err)}"
        ) from err
    return model.to(device).eval()


def _verify(payload: dict[str, Any], path: Path) -> None:
    """Raises ValueError unless ``payload``'s checksum matches its contents.

    Files written without a checksum are accepted with a warning.
    """
    expected = payload.get("sha256")
    if expected is None:
        warnings.warn(
            f"{path}: goal model saved without a checksum; loading it unverified "
            "(save it again to add one)",
            stacklevel=3,
        )
        return
    try:
        actual = _content_sha256(payload)
    except Exception as err:  # a damaged file can hold any structure
        raise ValueError(
            f"{path} is not a readable goal model file (malformed contents): {_one_line(err)}"
        ) from err
    if actual != expected:
        raise ValueError(
            f"{path}: contents differ from the SHA-256 recorded at save time: the file is "
            "corrupted or changed; re-run agrl discover"
        )


def _content_sha256(payload: dict[str, Any]) -> str:
    """SHA-256 of a payload's kind, config and state tensors (names, dtypes, shapes, bytes).

    The digest depends on the values only, not on how torch serialises them, so it is
    the same when recomputed from the loaded file with any torch version.
    """
    digest = hashlib.sha256()
    header = {"kind": payload["kind"], "config": payload["config"]}
    digest.update(json.dumps(header, sort_keys=True, default=repr).encode())
    state = payload["state_dict"]
    for name in sorted(state):
        value = state[name]
        if isinstance(value, torch.Tensor):
            tensor = value.detach().cpu().contiguous().reshape(-1)
            meta = [name, str(tensor.dtype), list(value.shape)]
            digest.update(b"\0" + json.dumps(meta).encode() + b"\0")
            digest.update(tensor.view(torch.uint8).numpy().tobytes())
        else:
            digest.update(b"\0" + json.dumps([name, value], default=repr).encode() + b"\0")
    return digest.hexdigest()


def _load_failure(error: BaseException) -> str:
    """Why ``torch.load(..., weights_only=True)`` failed, in a few words.

    Torch wraps a refused pickle in paragraphs of advice about ``weights_only=False``,
    which is wrong here (the loader never runs pickled code); only the reason is kept.
    """
    text = " ".join(str(error).split())
    marker = "WeightsUnpickler error:"
    if marker in text:
        reason = text.split(marker, 1)[1].split(" Check the documentation", 1)[0].strip()
        return f"not plain tensors and values ({reason})"
    return _one_line(error)


def _one_line(error: BaseException, limit: int = 300) -> str:
    """An exception's message on one line (whitespace collapsed), cut to ``limit`` characters.

    Torch and pickle errors can span paragraphs; the errors raised here are one line.
    """
    text = " ".join(str(error).split()) or type(error).__name__
    return text if len(text) <= limit else text[: limit - 3] + "..."
