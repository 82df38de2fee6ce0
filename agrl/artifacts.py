"""Files of a run directory, always written atomically (temp file in the same folder + rename),
so that a killed run never leaves a half-written artifact behind."""

from __future__ import annotations

import csv
import io
import json
import os
import shutil
import tempfile
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from agrl.modules._checksum import replace_path, sha256_file

__all__ = [
    "copy_atomic",
    "file_hashes",
    "read_csv",
    "replace_path",
    "write_config",
    "write_csv",
    "write_json",
    "write_text",
    "write_torch",
]


def write_text(path: str | Path, text: str) -> Path:
    """Writes ``text`` to ``path`` atomically."""
    return _write_atomic(path, "w", lambda file: file.write(text))


def write_torch(path: str | Path, obj: Any) -> Path:
    """Writes ``obj`` with ``torch.save``, atomically (tensors and plain values load with
    ``torch.load(path, weights_only=True)``)."""
    import torch

    return _write_atomic(path, "wb", lambda file: torch.save(obj, file))


def _write_atomic(path: str | Path, mode: str, write: Any) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    try:
        with os.fdopen(handle, mode) as file:
            write(file)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)
    return path


def write_json(path: str | Path, data: Any) -> Path:
    """Writes ``data`` as indented JSON, atomically."""
    return write_text(path, json.dumps(data, indent=2, sort_keys=True) + "\n")


def write_csv(path: str | Path, header: Sequence[str], rows: Iterable[Sequence[Any]]) -> Path:
    """Writes a CSV table, atomically."""
    buffer = io.StringIO()
    writer = csv.writer(buffer)
    writer.writerow(header)
    writer.writerows(rows)
    return write_text(path, buffer.getvalue())


def read_csv(path: str | Path) -> list[dict[str, str]]:
    """Rows of a CSV table as dicts."""
    with open(path, newline="") as file:
        return list(csv.DictReader(file))


def write_config(run_dir: str | Path, cfg: DictConfig) -> Path:
    """The run's resolved config as ``config.yaml``."""
    return write_text(Path(run_dir) / "config.yaml", OmegaConf.to_yaml(cfg, resolve=True))


def copy_atomic(source: str | Path, path: str | Path) -> Path:
    """Copies the file or folder ``source`` to ``path`` atomically (see :func:`replace_path`)."""
    source, path = Path(source), Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}."))
    try:
        if source.is_dir():
            staged = tmp / "copy"
            shutil.copytree(source, staged)
        else:
            staged = shutil.copy2(source, tmp / "copy")
        replace_path(staged, path)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return path


def file_hashes(path: str | Path, relative_to: str | Path) -> dict[str, str]:
    """SHA-256 of the file ``path``, or of each file below the folder ``path``, by their
    paths relative to ``relative_to`` (POSIX style, sorted)."""
    path = Path(path)
    files = sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else [path]
    return {file.relative_to(relative_to).as_posix(): sha256_file(file) for file in files}
