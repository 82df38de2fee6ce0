"""Reading run directories and grouping them into configurations (runs that differ only in
their seed)."""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import os
import re
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from omegaconf import OmegaConf
from omegaconf.errors import OmegaConfBaseException

from agrl.artifacts import read_csv

CONFIG_FILE = "config.yaml"
METRICS_FILE = "metrics.csv"
# Keys that tell replicates apart, or say where or how a run ran, not what it computes.
IGNORED_KEYS = (
    "seed",
    "run_dir",
    "resume",
    "device",
    "threads",
    "cache",
    "cache_dir",
    "logger.backend",
    "logger.project",
    "logger.offline",
)
# Keys that name what the paper compares; a label uses them first, so that it stays short
# even when one choice changes many derived keys (e.g. a different env group).
LABEL_KEYS = (
    "label",
    "env.name",
    "env.map",
    "explore.kind",
    "explore.selection",
    "goal_space.kind",
    "reward",
)
# Final metrics: their metrics.csv column and their path in eval.json.
METRIC_SOURCES = {
    "success": ("eval/success", ("success",)),
    "final_distance_median": ("eval/final_distance_median", ("final_distance_median",)),
    "sum_sq_error": ("eval/sum_sq_error", ("sum_sq_error",)),
    "waypoints_success": ("eval_waypoints/success", ("waypoints", "success")),
}
# discover.json keys read into Run.exploration, as named in ExplorationStats.
DISCOVER_KEYS = {
    "feasibility": "feasibility",
    "coverage": "goal_coverage",
    "archive_recall": "archive_recall",
    "reconstruction_error": "reconstruction_error",
}
_MISSING = object()


class ReportError(ValueError):
    """Input the report cannot use (no runs, an unreadable file); names the path."""


@dataclass(frozen=True)
class Run:
    """One run directory, as read.

    Attributes:
        path: the run directory.
        seed: its ``seed`` (``None`` when the config has none).
        config: its config flattened to dotted keys (``"goal_space.kind"``).
        curves: per final metric, the evaluated env steps and values (NaN rows dropped).
        final: the final value of each metric of :data:`METRIC_SOURCES` (``eval.json``, else the
            last ``metrics.csv`` row holding it); absent when the run has none.
        env_steps: env steps of the final evaluation (``None`` when unknown).
        seconds: the seconds its training loop had run (collection, replay, updates; not the
            evaluations) at its final evaluation: the ``seconds`` column of ``metrics.csv``
            (``None`` when the file has none).
        exploration: final ``coverage`` and ``cells`` of ``coverage.csv`` and the numbers
            of ``discover.json``, when present.
    """

    path: Path
    seed: int | None
    config: dict[str, Any]
    curves: dict[str, tuple[np.ndarray, np.ndarray]]
    final: dict[str, float]
    env_steps: int | None
    seconds: float | None
    exploration: dict[str, float]


@dataclass(frozen=True)
class Configuration:
    """Runs that share a configuration (they differ only in the ignored keys).

    Attributes:
        label: readable name, e.g. ``"goal_space.kind=vqvae"``.
        slug: the label as a file-name stem.
        settings: the grouping keys and their values.
        runs: the runs, by seed.
    """

    label: str
    slug: str
    settings: dict[str, Any]
    runs: tuple[Run, ...]

    @property
    def seeds(self) -> list[int | None]:
        """The runs' seeds."""
        return [run.seed for run in self.runs]


def find_run_dirs(paths: Iterable[str | Path]) -> list[Path]:
    """Run directories (folders holding ``config.yaml``) in or under ``paths``.

    Hidden folders are not searched: Hydra keeps its own ``config.yaml`` in ``.hydra/``.
    A run directory is not searched further.

    Raises:
        ReportError: a path does not exist, or no run directory is found at all.
    """
    found: dict[Path, None] = {}  # ordered set
    for path in map(Path, paths):
        if not path.exists():
            raise ReportError(f"{path}: no such file or directory")
        if (path / CONFIG_FILE).is_file():
            found[path.resolve()] = None
            continue
        for root, dirs, files in os.walk(path):
            if CONFIG_FILE in files:
                found[Path(root).resolve()] = None
                dirs.clear()
            else:
                dirs[:] = sorted(d for d in dirs if not d.startswith("."))
    if not found:
        joined = ", ".join(str(p) for p in paths)
        raise ReportError(f"no run directory (a folder with {CONFIG_FILE}) in {joined}")
    return list(found)


def _flatten(tree: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(tree, dict) and tree:
        flat: dict[str, Any] = {}
        for key, value in tree.items():
            flat.update(_flatten(value, f"{prefix}{key}."))
        return flat
    return {prefix[:-1]: tree}


def _float(text: str | None, path: Path, column: str) -> float:
    if text is None or text.strip() == "":
        return math.nan
    try:
        return float(text)
    except ValueError as error:
        raise ReportError(f"{path}: column {column!r} holds {text!r}, not a number") from error


def _read_json(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as error:
        raise ReportError(f"{path}: unreadable JSON ({error})") from error
    if not isinstance(data, dict):
        raise ReportError(f"{path}: expected a JSON object")
    return data


def _read_config(run_dir: Path) -> dict[str, Any]:
    path = run_dir / CONFIG_FILE
    try:
        # The stages write the config resolved; unresolved leftovers are compared as text.
        tree = OmegaConf.to_container(OmegaConf.load(path), resolve=False)
    except (OSError, yaml.YAMLError, OmegaConfBaseException) as error:
        raise ReportError(f"{path}: unreadable config ({error})") from error
    if not isinstance(tree, dict):
        raise ReportError(f"{path}: expected a mapping of config keys")
    return _flatten(tree)


def _rows(path: Path) -> list[dict[str, str]]:
    try:
        return read_csv(path)
    except (OSError, UnicodeDecodeError, csv.Error) as error:
        raise ReportError(f"{path}: unreadable ({error})") from error


def _read_metrics(path: Path) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    rows = _rows(path)
    if not rows:
        raise ReportError(f"{path}: no evaluation rows (the run has no metrics)")
    if "env_steps" not in rows[0]:
        raise ReportError(f"{path}: no 'env_steps' column, not an agrl metrics.csv")
    steps = np.array([_float(r["env_steps"], path, "env_steps") for r in rows])
    seconds = np.array([_float(r.get("seconds"), path, "seconds") for r in rows])
    columns = {
        metric: np.array([_float(r.get(column), path, column) for r in rows])
        for metric, (column, _) in METRIC_SOURCES.items()
    }
    return steps, seconds, columns


def _read_exploration(run_dir: Path) -> dict[str, float]:
    values: dict[str, float] = {}
    coverage_csv = run_dir / "coverage.csv"
    if coverage_csv.is_file():
        rows = _rows(coverage_csv)
        if rows:
            values["coverage"] = _float(rows[-1].get("coverage"), coverage_csv, "coverage")
            values["cells"] = _float(rows[-1].get("cells"), coverage_csv, "cells")
    discover_json = run_dir / "discover.json"
    if discover_json.is_file():
        data = _read_json(discover_json)
        for key, name in DISCOVER_KEYS.items():
            if isinstance(data.get(key), int | float):
                values[name] = float(data[key])
    return {k: v for k, v in values.items() if math.isfinite(v)}


def read_run(run_dir: str | Path, at_steps: int | None = None) -> Run:
    """Reads one run directory (which must hold ``metrics.csv``).

    Args:
        run_dir: the run directory.
        at_steps: read the run as it stood after this many env steps (its evaluations up
            to then; the last of them its final values), to compare runs of different
            budgets at a common one. ``None``: the whole run.

    Raises:
        ReportError: a file of the run is unreadable, the run has no metrics, or none at or
            before ``at_steps``.
    """
    run_dir = Path(run_dir)
    config = _read_config(run_dir)
    steps, seconds, columns = _read_metrics(run_dir / METRICS_FILE)
    if at_steps is not None:
        kept = steps <= at_steps
        if not kept.any():
            raise ReportError(
                f"{run_dir / METRICS_FILE}: no evaluation at or before {at_steps} env steps"
            )
        steps, seconds = steps[kept], seconds[kept]
        columns = {metric: v[kept] for metric, v in columns.items()}
    curves = {}
    final: dict[str, float] = {}
    env_steps: float = steps[-1]
    for metric, values in columns.items():
        keep = np.isfinite(steps) & np.isfinite(values)
        curves[metric] = (steps[keep], values[keep])
        if keep.any():
            final[metric] = float(values[keep][-1])
    eval_json = run_dir / "eval.json"
    data = _read_json(eval_json) if eval_json.is_file() else {}
    if at_steps is not None and data.get("env_steps") != env_steps:
        data = {}  # the run went on past at_steps: its final values are the metrics' rows
    if data:
        for metric, (_, keys) in METRIC_SOURCES.items():
            value = data
            for key in keys:
                value = value.get(key) if isinstance(value, dict) else None
            if isinstance(value, int | float) and math.isfinite(value):
                final[metric] = float(value)
        if isinstance(data.get("env_steps"), int | float):
            env_steps = data["env_steps"]
    if not final:
        raise ReportError(f"{run_dir}: no evaluation values in {METRICS_FILE} or eval.json")
    seed = config.get("seed")
    return Run(
        path=run_dir,
        seed=seed if isinstance(seed, int) else None,
        config=config,
        curves=curves,
        final=final,
        env_steps=int(env_steps) if math.isfinite(env_steps) else None,
        seconds=float(seconds[-1]) if math.isfinite(seconds[-1]) else None,
        exploration=_read_exploration(run_dir),
    )


def _canonical(value: Any) -> str:
    return "<missing>" if value is _MISSING else json.dumps(value, sort_keys=True, default=str)


def show_value(value: Any) -> str:
    """``value`` as a label or table shows it: strings as they are, the rest as JSON."""
    return value if isinstance(value, str) else json.dumps(value, default=str)


def _slug(label: str) -> str:
    return re.sub(r"[^A-Za-z0-9.-]+", "_", label).strip("_") or "all_runs"


def _label_keys(keys: list[str], groups: list[dict[str, Any]]) -> list[str]:
    """Keys of ``keys`` that tell ``groups`` apart, chosen greedily, the paper's keys first."""
    ordered = [k for k in LABEL_KEYS if k in keys] + sorted(k for k in keys if k not in LABEL_KEYS)
    chosen: list[str] = []
    distinct = 1
    for key in ordered:
        count = len({tuple(_canonical(g[k]) for k in [*chosen, key]) for g in groups})
        if count > distinct:
            chosen.append(key)
            distinct = count
        if distinct == len(groups):
            break
    return chosen


def _labels(keys: list[str], groups: list[dict[str, Any]], shorten: bool) -> list[str]:
    """``k=v, ...`` per group; shortened, where labels stay unique, to the non-default values.

    A key's default is the value most groups share (strictly): with one-factor ablations
    around a baseline, each ablation is then named by what it changes, and the baseline
    (nothing changed) in full.
    """
    full = [
        ", ".join(f"{k}={show_value(g[k])}" for k in keys if g[k] is not _MISSING) or "all runs"
        for g in groups
    ]
    if not shorten:
        return full
    defaults = {}
    for key in keys:  # each key has two values or more: it tells groups apart
        (top, top_count), (_, next_count) = Counter(_canonical(g[key]) for g in groups).most_common(
            2
        )
        if top_count > next_count:
            defaults[key] = top
    short = [
        ", ".join(
            f"{k}={show_value(g[k])}"
            for k in keys
            if g[k] is not _MISSING and _canonical(g[k]) != defaults.get(k)
        )
        or whole
        for g, whole in zip(groups, full)
    ]
    # A group that differs from another only by lacking a key would lose its name.
    return short if len(set(short)) == len(short) else full


def group_runs(runs: Sequence[Run], group_by: Sequence[str] | None = None) -> list[Configuration]:
    """Groups ``runs`` into configurations, sorted by label.

    Without ``group_by``, runs are grouped by every config key whose value differs between
    them, except :data:`IGNORED_KEYS`; labels name only the keys needed to tell the
    configurations apart (the paper's choices of :data:`LABEL_KEYS` first) and, where that
    keeps them unique, only the values that differ from the most common one. With
    ``group_by``, runs are grouped and labelled by exactly those keys.

    Raises:
        ReportError: a ``group_by`` key is in no run's config.
    """
    if group_by:
        for key in group_by:
            if not any(key in run.config for run in runs):
                raise ReportError(f"--group-by {key}: no run's config has this key")
        keys = list(group_by)
    else:
        all_keys = sorted({k for run in runs for k in run.config} - set(IGNORED_KEYS))
        keys = [
            k
            for k in all_keys
            if len({_canonical(run.config.get(k, _MISSING)) for run in runs}) > 1
        ]
    buckets: dict[tuple[str, ...], list[Run]] = {}
    for run in runs:
        signature = tuple(_canonical(run.config.get(k, _MISSING)) for k in keys)
        buckets.setdefault(signature, []).append(run)
    settings = [
        {k: members[0].config.get(k, _MISSING) for k in keys} for members in buckets.values()
    ]
    if group_by:
        labels = _labels(keys, settings, shorten=False)
    else:
        labels = _labels(_label_keys(keys, settings), settings, shorten=True)
    configurations = []
    for label, setting, members in zip(labels, settings, buckets.values()):
        members.sort(key=lambda r: (r.seed is None, r.seed or 0, str(r.path)))
        kept = {k: v for k, v in setting.items() if v is not _MISSING}
        configurations.append(Configuration(label, _slug(label), kept, tuple(members)))
    configurations.sort(key=lambda c: c.label)
    slugs: set[str] = set()
    for index, configuration in enumerate(configurations):
        if configuration.slug in slugs:  # labels differ only in characters a slug drops
            configurations[index] = dataclasses.replace(
                configuration, slug=f"{configuration.slug}_{index}"
            )
        slugs.add(configurations[index].slug)
    return configurations
