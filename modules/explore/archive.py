"""The Go-Explore archive: one representative state per cell, as a TensorDict.

Each cell holds the full restorable env state it was first reached in (the env's
``state_spec`` entries, what ``env.reset(td, set_state=True)`` needs), its goal features
(``"achieved_goal"``), how often it was visited and chosen, and the env step it was found at.

On disk an archive is a memmap TensorDict directory plus ``agrl_archive.json``, which
records the size, SHA-256, shape and dtype of each file so that :meth:`CellArchive.load`
refuses a truncated or altered archive rather than reading zero-filled or wrong cells.

Example:
    >>> import torch
    >>> from tensordict import TensorDict
    >>> from agrl.modules import CellArchive, DistanceCellRule
    >>> archive = CellArchive(DistanceCellRule(5.0))
    >>> states = TensorDict({"state": torch.rand(100, 3) * 50}, batch_size=[100])
    >>> added = archive.add(states, states["state"][:, :2], found_at=0)
    >>> len(archive) == added and archive.goals.shape[-1] == 2
    True
"""

from __future__ import annotations

import json
import shutil
import tempfile
import warnings
from pathlib import Path
from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase

from agrl.modules._checksum import replace_path, sha256_file
from agrl.modules.explore.cell_rules import CellRule, make_cell_rule

ARCHIVE_FORMAT = "agrl.CellArchive"
ARCHIVE_VERSION = 1
_META_FILE = "agrl_archive.json"
_COUNTERS = ("visits", "times_chosen", "found_at")


class CellArchive:
    """Cells of visited states, grown as exploration finds new ones.

    Args:
        cell_rule: decides which states open new cells.
        capacity: initial number of preallocated cells (doubled when full).
    """

    def __init__(self, cell_rule: CellRule, capacity: int = 1024) -> None:
        self.cell_rule = cell_rule
        self._capacity = max(int(capacity), 1)
        self._data: TensorDictBase | None = None
        self._size = 0

    def __len__(self) -> int:
        return self._size

    @property
    def data(self) -> TensorDictBase:
        """All cells: ``"state"`` (sub-TensorDict), ``"achieved_goal"``, ``"visits"``,
        ``"times_chosen"``, ``"found_at"``, batch size ``[cells]``."""
        if self._data is None:
            raise ValueError("the archive is empty")
        return self._data[: self._size]

    @property
    def goals(self) -> torch.Tensor:
        """Goal features of the cells ``[cells, goal_dim]``."""
        return self.data["achieved_goal"]

    @property
    def states(self) -> torch.Tensor:
        """What the goal model trains on: the cells' goal features (alias of :attr:`goals`)."""
        return self.goals

    @property
    def env_states(self) -> TensorDictBase:
        """Restorable env states of the cells, batch size ``[cells]``."""
        return self.data["state"]

    def _grow_to(self, size: int, like: TensorDictBase) -> None:
        if self._data is None:
            capacity = max(self._capacity, size)
            self._data = like[:1].expand(capacity).clone().zero_()
            return
        if size > self._data.shape[0]:
            bigger = self._data[:1].expand(max(size, 2 * self._data.shape[0])).clone()
            bigger[: self._size] = self._data[: self._size]
            self._data = bigger

    def add(
        self,
        states: TensorDictBase,
        goals: torch.Tensor,
        found_at: int | torch.Tensor,
        dedup: bool = True,
    ) -> int:
        """Adds the states that open new cells; counts a visit for those that fall in old ones.

        Args:
            states: restorable env states, batch size ``[M]``, in visit order.
            goals: their goal features ``[M, goal_dim]``.
            found_at: env step (scalar or ``[M]``) at which each state was reached.
            dedup: when False every state becomes a cell (the uniform baseline's samples).

        Returns:
            The number of new cells.
        """
        if states.batch_size[:1] != goals.shape[:1] or goals.ndim != 2:
            raise ValueError(
                f"states (batch {tuple(states.batch_size)}) and goals {tuple(goals.shape)} "
                "must be [M] and [M, goal_dim]"
            )
        if not torch.isfinite(goals).all():
            raise ValueError("goal features contain NaN or infinite values")
        found_at = torch.as_tensor(found_at, dtype=torch.int64, device=goals.device)
        found_at = found_at.expand(len(goals))
        if dedup and self._size:
            matched, new = self.cell_rule.assign(self.goals, goals)
            hits = matched[matched >= 0]
            self._data["visits"].index_add_(0, hits, torch.ones_like(hits))
        elif dedup:
            _, new = self.cell_rule.assign(goals[:0], goals)
        else:
            new = torch.arange(len(goals), device=goals.device)
        if len(new) == 0:
            return 0
        cells = TensorDict(
            {
                "state": states[new],
                "achieved_goal": goals[new],
                "visits": torch.ones(len(new), dtype=torch.int64, device=goals.device),
                "times_chosen": torch.zeros(len(new), dtype=torch.int64, device=goals.device),
                "found_at": found_at[new],
            },
            batch_size=[len(new)],
        )
        self._grow_to(self._size + len(new), cells)
        self._data[self._size : self._size + len(new)] = cells
        self._size += len(new)
        return len(new)

    def mark_chosen(self, cells: torch.Tensor) -> None:
        """Counts one selection for each (possibly repeated) cell index."""
        self._data["times_chosen"].index_add_(0, cells, torch.ones_like(cells))

    # ------------------------------------------------------------ persistence
    def state_dict(self) -> dict[str, Any]:
        """Cells and rule, for collector checkpoints."""
        return {"cells": self.data.clone() if self._size else None, "rule": self.cell_rule.spec()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.cell_rule = make_cell_rule(state["rule"])
        cells = state["cells"]
        self._data, self._size = (None, 0) if cells is None else (cells.clone(), len(cells))

    def save(self, path: str | Path) -> Path:
        """Writes the cells as a memmap TensorDict directory, atomically (temp dir + rename).

        The metadata file records every file of the directory with its byte size and
        SHA-256, and each tensor's shape and dtype, so :meth:`load` can refuse a truncated
        or altered archive instead of reading zeros or wrong values from it.

        Args:
            path: the archive directory; it is replaced if it exists.

        Returns:
            ``path``.
        """
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}."))
        try:
            data = self.data
            data.memmap(tmp, copy_existing=True)
            meta = {
                "format": ARCHIVE_FORMAT,
                "version": ARCHIVE_VERSION,
                "cells": self._size,
                "rule": self.cell_rule.spec(),
                "files": _file_records(tmp, data),
            }
            (tmp / _META_FILE).write_text(json.dumps(meta, indent=2))
            replace_path(tmp, path)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
        return path

    @classmethod
    def load(cls, path: str | Path) -> CellArchive:
        """Reads an archive written by :meth:`save` (into memory, so it can keep growing).

        Each recorded file is checked before tensordict reads it: its size first (cheap,
        catches truncation), then its SHA-256 (catches changed bytes of the same size).
        The stored files are never written to: tensordict opens memmaps writable and
        extends short files, so the directory is copied to a temporary folder, the copy is
        verified and read, and the copy is deleted.

        Archives whose metadata has no ``"files"`` record (saved without checksums) still
        load, with a warning; their files are only checked against the sizes their
        tensordict metadata implies.

        Args:
            path: a directory written by :meth:`save`.

        Returns:
            The archive, held in memory.

        Raises:
            ValueError: the directory is missing, not an agrl archive, or corrupt; the
                message is one line naming the damaged file.
        """
        path = Path(path)
        meta_file = path / _META_FILE
        if not meta_file.is_file():
            raise ValueError(f"{path} is not an agrl archive directory (no {_META_FILE})")
        try:
            meta = json.loads(meta_file.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as error:
            raise ValueError(f"{meta_file} is corrupt: {error}") from error
        if not isinstance(meta, dict):
            raise ValueError(f"{meta_file} is corrupt: not a JSON object")
        if meta.get("format") != ARCHIVE_FORMAT or meta.get("version") != ARCHIVE_VERSION:
            raise ValueError(
                f"{path} holds {meta.get('format')!r} v{meta.get('version')}, "
                f"expected {ARCHIVE_FORMAT!r} v{ARCHIVE_VERSION}"
            )
        records = meta.get("files")
        if records is None:
            warnings.warn(
                f"{path}: archive saved without checksums; loading it with size checks only "
                "(save it again to add them)",
                stacklevel=2,
            )
        else:
            records = _checked_records(records, meta_file)
            for name, record in records.items():  # sizes first: a stat per file
                _check_size(path, name, record)
        with tempfile.TemporaryDirectory(prefix="agrl-archive-") as scratch:
            copy = Path(scratch) / path.name
            shutil.copytree(path, copy)
            for name, record in (records or {}).items():
                if sha256_file(copy / name) != record["sha256"]:
                    what = ", ".join(filter(None, [f"{record['bytes']} bytes", _layout(record)]))
                    raise ValueError(
                        f"{path / name}: SHA-256 differs from the one recorded at save time "
                        f"({what}): the file is corrupted or changed; {_REMEDY}"
                    )
            sizes = {f: f.stat().st_size for f in copy.rglob("*.memmap") if f.is_file()}
            try:
                stored = TensorDict.load_memmap(copy)
            except Exception as error:  # tensordict raises many kinds on damaged files
                reason = _one_line(error)
                raise ValueError(
                    f"{path}: the archive's tensors cannot be read ({reason})"
                ) from error
            _check_layout(stored, path, copy, sizes, records or {})
            cells = stored.clone()
            del stored  # release the memmaps before the copy is deleted
        missing = {"state", "achieved_goal", *_COUNTERS} - set(cells.keys())
        if missing or len(cells) != meta.get("cells"):
            raise ValueError(
                f"{path} is corrupt: missing entries {sorted(missing)} or "
                f"{len(cells)} cells where the metadata says {meta.get('cells')}"
            )
        archive = cls(make_cell_rule(meta["rule"]), capacity=len(cells))
        archive._data, archive._size = cells, len(cells)
        return archive


_REMEDY = "re-run agrl explore"


def _memmap_name(key: str | tuple[str, ...]) -> str:
    """The file, relative to the archive directory, that tensordict stores ``key`` in."""
    parts = (key,) if isinstance(key, str) else key
    return "/".join(parts) + ".memmap"


def _dtype_name(dtype: torch.dtype) -> str:
    return str(dtype).removeprefix("torch.")


def _layout(record: dict[str, Any]) -> str:
    """``"shape [3717, 2] float32"`` for a tensor's record, ``""`` for other files."""
    return f"shape {record['shape']} {record.get('dtype')}" if "shape" in record else ""


def _bracketed(record: dict[str, Any]) -> str:
    """``" (shape [3717, 2] float32)"`` for a tensor's record, ``""`` for other files."""
    return f" ({_layout(record)})" if "shape" in record else ""


def _one_line(error: BaseException, limit: int = 300) -> str:
    """An exception's message on one line (whitespace collapsed), cut to ``limit`` characters.

    Torch and pickle errors can span paragraphs; the errors raised here are one line.
    """
    text = " ".join(str(error).split()) or type(error).__name__
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _file_records(directory: Path, data: TensorDictBase) -> dict[str, dict[str, Any]]:
    """Size and SHA-256 of every file under ``directory``, plus shape and dtype of tensors.

    Args:
        directory: the memmap directory ``data`` was just written to.
        data: the TensorDict written there.

    Returns:
        Records keyed by POSIX path relative to ``directory``, sorted.
    """
    tensors = {
        _memmap_name(key): tensor
        for key, tensor in data.items(include_nested=True, leaves_only=True)
        if isinstance(tensor, torch.Tensor)
    }
    records = {}
    for file in sorted(directory.rglob("*")):
        name = file.relative_to(directory).as_posix()
        if not file.is_file() or name == _META_FILE:
            continue
        record: dict[str, Any] = {}
        if name in tensors:
            record["shape"] = list(tensors[name].shape)
            record["dtype"] = _dtype_name(tensors[name].dtype)
        record["bytes"] = file.stat().st_size
        record["sha256"] = sha256_file(file)
        records[name] = record
    return records


def _checked_records(records: Any, meta_file: Path) -> dict[str, dict[str, Any]]:
    """The ``"files"`` record of the metadata, refused unless well formed and inside the archive."""
    if not isinstance(records, dict):
        raise ValueError(f"{meta_file} is corrupt: 'files' is not a JSON object")
    for name, record in records.items():
        parts = Path(name).parts
        if (
            not parts
            or Path(name).is_absolute()
            or ".." in parts
            or not isinstance(record, dict)
            or not isinstance(record.get("bytes"), int)
            or not isinstance(record.get("sha256"), str)
        ):
            raise ValueError(f"{meta_file} is corrupt: bad file record {name!r}: {record!r}")
    return records


def _size_error(file: Path, size: int, record: dict[str, Any]) -> ValueError:
    """The one-line error for a file of ``size`` bytes where ``record`` expects another."""
    return ValueError(
        f"{file}: {size} bytes, expected {record['bytes']}{_bracketed(record)}: the file is "
        f"truncated or changed; {_REMEDY}"
    )


def _check_size(path: Path, name: str, record: dict[str, Any]) -> None:
    """Raises ValueError unless ``path / name`` exists with the recorded byte size."""
    file = path / name
    if not file.is_file():
        raise ValueError(
            f"{file}: missing, expected {record['bytes']} bytes{_bracketed(record)}: the archive "
            f"is incomplete; {_REMEDY}"
        )
    size = file.stat().st_size
    if size != record["bytes"]:
        raise _size_error(file, size, record)


def _check_layout(
    stored: TensorDictBase,
    path: Path,
    copy: Path,
    sizes: dict[Path, int],
    records: dict[str, dict[str, Any]],
) -> None:
    """Raises ValueError unless every tensor read from ``copy`` matches its file and record.

    Args:
        stored: what ``TensorDict.load_memmap`` read from ``copy``.
        path: the archive directory ``copy`` was copied from (named in errors).
        copy: the copy that was read.
        sizes: byte sizes of the copy's memmap files, taken before tensordict opened them
            (it extends short files to the size their metadata implies).
        records: the metadata's file records; empty for archives saved without them.
    """
    for key, tensor in stored.items(include_nested=True, leaves_only=True):
        if not isinstance(tensor, torch.Tensor):
            continue
        name = _memmap_name(key)
        found = {
            "bytes": tensor.numel() * tensor.element_size(),
            "shape": list(tensor.shape),
            "dtype": _dtype_name(tensor.dtype),
        }
        size = sizes.get(copy / name)
        if size is not None and size != found["bytes"]:
            raise _size_error(path / name, size, found)
        record = records.get(name, found)
        if (record.get("shape"), record.get("dtype")) != (found["shape"], found["dtype"]):
            raise ValueError(
                f"{path / name}: read as {_layout(found)}, recorded as "
                f"{_layout(record) or 'no tensor'}; {_REMEDY}"
            )
