"""The default run directory: a new timestamped folder, or with ``resume=true`` the latest run.

``agrl/conf/config.yaml`` sets ``run_dir: ${agrl_run_dir:runs,${resume}}``, so ``agrl run``
writes to ``runs/<date>_<time>/`` and ``agrl run resume=true`` continues the run under
``runs/`` that was active last (or starts a new one when there is none). An explicit
``run_dir=PATH`` overrides both.
"""

from __future__ import annotations

from datetime import datetime
from pathlib import Path

from omegaconf import OmegaConf

RESOLVER = "agrl_run_dir"
STAGE_DIR = "stages"  # each run directory's stage records (agrl.pipeline)


def new_or_latest_run_dir(root: str, resume: bool) -> str:
    """With ``resume``, the run under ``root`` active last; else (or if there is none) a new
    ``root/<date>_<time>``."""
    root_dir = Path(root)
    runs = [p for p in root_dir.glob("*") if (p / STAGE_DIR).is_dir()] if resume else []
    if runs:
        return str(max(runs, key=lambda p: (p / STAGE_DIR).stat().st_mtime))
    return str(root_dir / datetime.now().strftime("%Y-%m-%d_%H-%M-%S"))


def register_resolvers() -> None:
    """Registers ``${agrl_run_dir:ROOT,RESUME}`` (evaluated once per config)."""
    OmegaConf.register_new_resolver(RESOLVER, new_or_latest_run_dir, replace=True, use_cache=True)
