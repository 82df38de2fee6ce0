"""Fingerprints of what a stage's outputs depend on besides its config: code and libraries.

A stage's code is the module of its ``run`` function and every module of the same top-level
package that it imports, transitively (read from the sources, so imports inside functions
count). A package whose ``__init__`` re-exports its submodules (``agrl.modules``,
``agrl.envs``) imports all of them; its data files (maps, MJCF models) count too. Editing
a file of ``agrl/learn/`` thus changes the fingerprints of learning and distillation, not of
exploration; editing a module of ``agrl.modules`` changes every stage's.

Example:
    >>> from agrl.fingerprint import code_fingerprint, library_versions
    >>> len(code_fingerprint("agrl.explore"))
    64
    >>> sorted(library_versions())[:2]
    ['dm-control', 'mujoco']
"""

from __future__ import annotations

import ast
import functools
import hashlib
import importlib.metadata
import importlib.util
from pathlib import Path

# Libraries whose numerics a stage's outputs depend on.
LIBRARIES = ("torch", "torchrl", "tensordict", "mujoco", "dm-control", "numpy", "scipy")
IGNORED_PARTS = ("__pycache__",)


def read_source(path: Path) -> bytes:
    """The bytes of a source or data file (a seam for tests that simulate an edit)."""
    return path.read_bytes()


def _module_files(name: str) -> dict[str, Path]:
    """A module's source file, or for a package below the top level every file below its
    folder, by a name independent of where it is installed (``agrl.envs:assets/dots.pbm``)."""
    spec = importlib.util.find_spec(name)
    if spec is None or spec.origin is None:
        return {}
    if spec.submodule_search_locations is None or "." not in name:
        package = name if spec.submodule_search_locations is not None else name.rpartition(".")[0]
        return {f"{package}:{Path(spec.origin).name}": Path(spec.origin)}
    files = {}
    for folder in map(Path, spec.submodule_search_locations):
        for path in folder.rglob("*"):
            if path.is_file() and not any(part in IGNORED_PARTS for part in path.parts):
                files[f"{name}:{path.relative_to(folder).as_posix()}"] = path
    return files


def _module_exists(name: str) -> bool:
    try:
        return importlib.util.find_spec(name) is not None
    except ModuleNotFoundError:  # an attribute of a module: ``from agrl.x import NAME``
        return False


def _imported(source: bytes, top: str) -> set[str]:
    """The modules of package ``top`` that ``source`` imports (``from agrl import x``: the
    submodule ``agrl.x`` when there is one)."""
    names: set[str] = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
            names.update(f"{node.module}.{alias.name}" for alias in node.names)
    return {n for n in names if n.split(".")[0] == top and _module_exists(n)}


def code_files(module: str) -> dict[str, Path]:
    """The source and data files ``module``'s behaviour depends on (see the module doc),
    by install-independent names."""
    top = module.split(".")[0]
    seen: set[str] = set()
    files: dict[Path, str] = {}
    pending = [module]
    while pending:
        name = pending.pop()
        if name in seen or not _module_exists(name):
            continue
        seen.add(name)
        for file_name, path in _module_files(name).items():
            if path in files:
                # A file reached both as a module and inside a package (agrl.modules.x.y):
                # one name for it whichever way the walk came first (the order of a set).
                files[path] = min(files[path], file_name)
                continue
            files[path] = file_name
            if path.suffix == ".py":
                pending += [n for n in _imported(read_source(path), top) if n not in seen]
    return dict(sorted((file_name, path) for path, file_name in files.items()))


@functools.cache
def code_fingerprint(module: str) -> str:
    """SHA-256 over the names and contents of :func:`code_files` of ``module`` (computed
    once per process: the code does not change while it runs)."""
    digest = hashlib.sha256()
    for name, path in code_files(module).items():
        digest.update(name.encode() + b"\0" + hashlib.sha256(read_source(path)).digest())
    return digest.hexdigest()


def library_versions() -> dict[str, str]:
    """The installed versions of :data:`LIBRARIES` (``"absent"`` for one not installed)."""
    versions = {}
    for name in LIBRARIES:
        try:
            versions[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            versions[name] = "absent"
    return versions
