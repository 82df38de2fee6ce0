"""The Go-Explore archive: one representative state per cell, as a TensorDict.

Each cell holds the full restorable env state it was first reached in (the env's
``state_spec`` entries, what ``env.reset(td, set_state=True)`` needs), its goal features
(``"achieved_goal"``), how often it was visited and chosen, and the env step it was found at.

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
from pathlib import Path
from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase

from agrl.artifacts import replace_path
from agrl.modules.cell_rules import CellRule, make_cell_rule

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
        """Writes the cells as a memmap TensorDict directory, atomically (temp dir + rename)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}."))
        try:
            self.data.memmap(tmp, copy_existing=True)
            meta = {
                "format": ARCHIVE_FORMAT,
                "version": ARCHIVE_VERSION,
                "cells": self._size,
                "rule": self.cell_rule.spec(),
            }
            (tmp / _META_FILE).write_text(json.dumps(meta, indent=2))
            replace_path(tmp, path)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
        return path

    @classmethod
    def load(cls, path: str | Path) -> CellArchive:
        """Reads an archive written by :meth:`save` (into memory, so it can keep growing).

        Raises:
            ValueError: the directory is missing, not an agrl archive, or corrupt.
        """
        path = Path(path)
        meta_file = path / _META_FILE
        if not meta_file.is_file():
            raise ValueError(f"{path} is not an agrl archive directory (no {_META_FILE})")
        try:
            meta = json.loads(meta_file.read_text())
        except json.JSONDecodeError as error:
            raise ValueError(f"{meta_file} is corrupt: {error}") from error
        if meta.get("format") != ARCHIVE_FORMAT or meta.get("version") != ARCHIVE_VERSION:
            raise ValueError(
                f"{path} holds {meta.get('format')!r} v{meta.get('version')}, "
                f"expected {ARCHIVE_FORMAT!r} v{ARCHIVE_VERSION}"
            )
        try:
            cells = TensorDict.load_memmap(path).clone()
        except Exception as error:  # tensordict raises many kinds on damaged files
            raise ValueError(f"{path}: the archive's tensors cannot be read ({error})") from error
        missing = {"state", "achieved_goal", *_COUNTERS} - set(cells.keys())
        if missing or len(cells) != meta.get("cells"):
            raise ValueError(
                f"{path} is corrupt: missing entries {sorted(missing)} or "
                f"{len(cells)} cells where the metadata says {meta.get('cells')}"
            )
        archive = cls(make_cell_rule(meta["rule"]), capacity=len(cells))
        archive._data, archive._size = cells, len(cells)
        return archive
