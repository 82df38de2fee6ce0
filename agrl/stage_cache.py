"""The stage cache's entries, ``cache_dir/<stage>/<key>/``: a finished stage's outputs and its
record, shared by every run (and every job of a multirun, on one machine or a cluster's
shared filesystem) whose stage has the same key.

An entry is published whole: built in a temporary folder beside it and renamed into place
with one ``os.rename`` (atomic on POSIX file systems and on an NFS server), so readers see
either no entry or a complete one, two jobs publishing one key leave one job's entry, and a
job killed midway leaves only a temporary, which no reader looks at. A reader copies an entry
into a hidden folder of its run directory and moves it into place only when the copy matches
the record it read first.
"""

from __future__ import annotations

import errno
import json
import os
import shutil
import tempfile
import time
import uuid
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from agrl.artifacts import copy_atomic, file_hashes, replace_path
from agrl.modules._checksum import sha256_file

# The cache entry's record, beside its outputs.
RECORD_FILE = "record.json"
# Names in ``cache_dir/<stage>/`` that readers never look at (keys are hex digests): entries
# being built, and replaced entries being deleted.
TMP_PREFIX = ".tmp-"
TRASH_PREFIX = ".trash-"
# A temporary this old belongs to a killed job: a live one renames it within minutes, and a
# day also absorbs clocks that differ between the machines sharing the cache.
STALE_TMP_SECONDS = 24 * 3600
# Renames tried before giving up a publication that other jobs keep interfering with.
PUBLISH_ATTEMPTS = 8
# Copies of an entry tried before a reader ignores it.
READ_ATTEMPTS = 2
# What ``os.rename`` of a folder says when its destination is taken (not empty, or a file).
TAKEN = (errno.EEXIST, errno.ENOTEMPTY, errno.ENOTDIR)


def outputs_hashes(root: Path, outputs: Sequence[str]) -> dict[str, str]:
    """The SHA-256 of every file of ``outputs`` (files or folders under ``root``) that exists,
    by its path relative to ``root``."""
    hashes: dict[str, str] = {}
    for output in outputs:
        if (root / output).exists():
            hashes.update(file_hashes(root / output, root))
    return hashes


def first_mismatch(root: Path, expected: dict[str, str]) -> str | None:
    """The first file of ``expected`` (relative to ``root``) that is missing or whose hash
    differs, said in a few words; ``None`` when all match."""
    for name, digest in sorted(expected.items()):
        path = root / name
        if not path.is_file():
            return f"{path} is missing"
        if sha256_file(path) != digest:
            return f"{path} has changed since the stage wrote it"
    return None


def read_entry(entry: Path, outputs: Sequence[str], run_dir: Path) -> dict[str, Any] | None:
    """The record of the cache entry ``entry``, its ``outputs`` copied into ``run_dir`` and
    verified.

    The outputs are copied into a hidden folder of ``run_dir`` and checked against
    the record read first; only a complete, matching copy is moved into place, so an
    entry that another job replaces or removes during the copy never leaves a mix of
    files behind. Such a copy is tried once more (the entry may be whole again).

    Returns:
        The entry's record, or ``None`` when there is no usable entry (none, or one whose
        files do not match its record): the stage then runs.
    """
    problem = None
    for _ in range(READ_ATTEMPTS):
        if not (entry / RECORD_FILE).is_file():
            return None
        run_dir.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(dir=run_dir, prefix=".from-cache-"))
        try:
            record, problem = _copy_entry(outputs, entry, staging)
            if record is not None:
                for output in outputs:
                    if (staging / output).exists():
                        (run_dir / output).parent.mkdir(parents=True, exist_ok=True)
                        replace_path(staging / output, run_dir / output)
                return record
        finally:
            shutil.rmtree(staging, ignore_errors=True)
    warnings.warn(f"ignoring the cache entry {entry}: {problem}", stacklevel=2)
    return None


def publish_entry(entry: Path, outputs: Sequence[str], run_dir: Path, record_path: Path) -> None:
    """Publishes the ``outputs`` of ``run_dir`` and the stage record at ``record_path`` as the
    cache entry ``entry``, whole.

    The entry is built in a temporary sibling folder and renamed into place, so readers
    see either no entry or a complete one, and a job killed meanwhile leaves only its
    temporary. A complete entry already there (another job's) is kept; an invalid one
    is renamed aside and replaced (see :func:`_publish`).
    """
    entry.parent.mkdir(parents=True, exist_ok=True)
    _remove_leftovers(entry.parent)
    if _entry_record(outputs, entry)[0] is not None:
        return
    tmp = entry.parent / f"{TMP_PREFIX}{entry.name}-{uuid.uuid4().hex}"
    try:
        tmp.mkdir()
        for output in outputs:
            if (run_dir / output).exists():
                copy_atomic(run_dir / output, tmp / output)
        copy_atomic(record_path, tmp / RECORD_FILE)
        # Only complete entries may take the entry's name (see _publish).
        problem = _entry_record(outputs, tmp)[1]
        if problem is not None:
            warnings.warn(f"not publishing {entry}: {problem}", stacklevel=2)
            return
        _publish(outputs, tmp, entry)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _entry_record(outputs: Sequence[str], root: Path) -> tuple[dict[str, Any] | None, str | None]:
    """The record of the cache entry at ``root`` when the entry is complete: its outputs are
    exactly the files its record lists, with their hashes.

    Returns:
        ``(record, None)`` for a complete entry, else ``(None, why)``; an entry that vanishes
        or changes while being read is not complete.
    """
    try:
        record = json.loads((root / RECORD_FILE).read_text())
    except FileNotFoundError:
        return None, f"{root / RECORD_FILE} is missing"
    except (OSError, ValueError):
        return None, "its record is unreadable"
    if not isinstance(record, dict) or not isinstance(record.get("outputs"), dict):
        return None, "its record is unreadable"
    try:
        if outputs_hashes(root, outputs) == record["outputs"]:
            return record, None
        return None, first_mismatch(root, record["outputs"]) or "it holds files its record omits"
    except OSError as error:
        return None, f"it changed while being read ({error})"


def _copy_entry(
    outputs: Sequence[str], entry: Path, staging: Path
) -> tuple[dict[str, Any] | None, str | None]:
    """Copies the record, then the outputs of the cache entry ``entry`` into ``staging``, and
    checks the copy (as :func:`_entry_record`): files of an entry replaced after its record
    was read do not match that record."""
    try:
        shutil.copy2(entry / RECORD_FILE, staging / RECORD_FILE)
        for output in outputs:
            if (entry / output).is_dir():
                shutil.copytree(entry / output, staging / output)
            elif (entry / output).exists():
                (staging / output).parent.mkdir(parents=True, exist_ok=True)
                shutil.copy2(entry / output, staging / output)
    except OSError as error:
        return None, f"it changed while being copied ({error})"
    return _entry_record(outputs, staging)


def _publish(outputs: Sequence[str], tmp: Path, entry: Path) -> None:
    """Moves the complete entry ``tmp`` to ``entry``, unless a complete entry is there.

    Every move is one ``os.rename`` (atomic on POSIX file systems and on an NFS server).
    When ``entry`` is taken: a complete entry (another job's) is kept; an invalid one is
    renamed aside to a trash name and ``tmp`` is tried again, then the trash is deleted.
    Only complete folders are ever renamed to ``entry``, and a job renaming one aside always
    goes on to rename its own in or to find a complete one there, so once every publisher is
    done ``entry`` holds one job's complete entry (a job killed between the two renames
    leaves no entry, which the next publisher fills).
    """
    trash = []
    try:
        for _ in range(PUBLISH_ATTEMPTS):
            try:
                os.rename(tmp, entry)
                return
            except FileNotFoundError:
                # ``tmp`` is gone: renamed already (an NFS client retrying the rename) or
                # removed as a stale temporary; nothing is left to publish.
                return
            except OSError as error:
                if error.errno not in TAKEN:
                    raise
            if _entry_record(outputs, entry)[0] is not None:
                return
            aside = entry.parent / f"{TRASH_PREFIX}{entry.name}-{uuid.uuid4().hex}"
            try:
                os.rename(entry, aside)
                trash.append(aside)
            except FileNotFoundError:
                pass  # another job moved it aside first
        warnings.warn(
            f"not publishing {entry}: other jobs kept replacing it meanwhile", stacklevel=3
        )
    finally:
        for path in trash:
            shutil.rmtree(path, ignore_errors=True)


def _remove_leftovers(folder: Path) -> None:
    """Deletes the trash of ``folder`` (a stage's cache folder) and the temporaries older
    than :data:`STALE_TMP_SECONDS`, which killed jobs left there.

    Trash is never read, so any age is safe to delete; a younger temporary may still be
    filled by a live job.
    """
    now = time.time()
    with os.scandir(folder) as paths:
        for path in paths:
            try:
                stale = path.name.startswith(TRASH_PREFIX) or (
                    path.name.startswith(TMP_PREFIX)
                    and now - path.stat(follow_symlinks=False).st_mtime > STALE_TMP_SECONDS
                )
            except FileNotFoundError:
                continue  # deleted by another job meanwhile
            if stale:
                shutil.rmtree(path.path, ignore_errors=True)
