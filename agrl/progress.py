"""The stages' progress bars: tqdm, off in the jobs of a Hydra multirun.

The jobs of a sweep share one terminal (the joblib launcher runs several at once), where their
bars would overwrite each other's lines; their metrics still go to ``metrics.csv`` and the
run's metric loggers. ``TQDM_DISABLE=1`` in the environment turns every bar off (tqdm reads
it), e.g. for a log file.

Example:
    >>> from agrl.progress import progress_bar
    >>> with progress_bar(total=3, desc="demo", disable=True) as bar:
    ...     bar.update(3)
    >>> progress_bar(range(2), disable=True).disable
    True
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from tqdm import tqdm


def in_multirun() -> bool:
    """Whether this process runs a job of a Hydra multirun (``agrl <stage> -m``, recipes)."""
    return HydraConfig.initialized() and HydraConfig.get().mode == RunMode.MULTIRUN


def progress_bar(iterable: Iterable | None = None, **kwargs: Any) -> tqdm:
    """A ``tqdm(iterable, **kwargs)`` bar, disabled in a multirun's jobs."""
    if in_multirun():
        kwargs["disable"] = True
    return tqdm(iterable, **kwargs)
