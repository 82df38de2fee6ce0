"""File checksums and atomic replacement, for artifacts that are verified when read back.

A stored file can be truncated by a full disk or an interrupted copy, or changed by hand;
recording its SHA-256 when writing it lets a reader refuse it instead of computing on
damaged data. Writers stage their output next to the destination and move it into place
with :func:`replace_path`, so readers only ever see a complete version.

Example:
    >>> import tempfile
    >>> from pathlib import Path
    >>> with tempfile.TemporaryDirectory() as d:
    ...     file = Path(d) / "data.bin"
    ...     _ = file.write_bytes(b"abc")
    ...     sha256_file(file)[:16]
    'ba7816bf8f01cfea'
"""

from __future__ import annotations

import hashlib
import os
import shutil
from pathlib import Path

__all__ = ["replace_path", "sha256_file"]

_CHUNK = 1 << 20


def sha256_file(path: str | os.PathLike, chunk_size: int = _CHUNK) -> str:
    """SHA-256 of a file's bytes, read in chunks so large files need little memory.

    Args:
        path: the file to hash.
        chunk_size: bytes read at a time.

    Returns:
        The digest as 64 lowercase hex characters (as ``sha256sum`` prints it).

    Raises:
        OSError: the file cannot be read (e.g. ``FileNotFoundError``).
    """
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        while chunk := f.read(chunk_size):
            digest.update(chunk)
    return digest.hexdigest()


def replace_path(tmp: str | os.PathLike, path: str | os.PathLike) -> Path:
    """Moves the finished file or folder ``tmp`` to ``path``, replacing what was there.

    ``tmp`` must be on the same file system as ``path`` (ideally in the same folder), so
    the move is a rename. A file replaces a file in one atomic rename. A folder cannot be
    renamed over a non-empty folder, so the old folder is first renamed aside and deleted
    after the new one is in place; only between those two renames is ``path`` absent, and
    it never holds a mix of old and new files.

    Args:
        tmp: the complete new version.
        path: where it goes.

    Returns:
        ``path``.
    """
    tmp, path = Path(tmp), Path(path)
    if tmp.is_dir() and path.exists():
        old = path.with_name(f".{path.name}.old")
        shutil.rmtree(old, ignore_errors=True)
        os.replace(path, old)
        os.replace(tmp, path)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.replace(tmp, path)
    return path
