"""The report stage: ``agrl report RUNS_DIR... [--out DIR] [--group-by KEY ...]``.

Reads finished (or partly finished) run directories, groups them into *configurations*
(runs whose configs differ only in ``seed``), and writes, paper style (section V, figs. 7-9:
median over replicates with the 25-75th percentile band):

- ``learning_curves.png``: success, median final distance and sum of squared errors against
  env steps, one line and band per configuration;
- ``final_performance.csv``: per configuration and metric, n, median, IQR, range and, from
  :data:`MIN_BOOTSTRAP_RUNS` seeds on, a percentile bootstrap 95% confidence interval of the
  mean of the final evaluation (with fewer seeds a bootstrap interval is too unreliable to
  print, and the range is the interval the report gives);
- ``mann_whitney.csv`` and ``mann_whitney.json``: two-sided Mann-Whitney U tests between every
  pair of configurations on final success and sum of squared errors, each with its raw
  p-value and its Benjamini-Hochberg adjusted one; the adjustment's family is every test of
  the report (all metrics, all pairs), and "significant" always means an adjusted p-value
  below :data:`SIGNIFICANCE_LEVEL`;
- ``exploration.csv`` (when runs have ``coverage.csv`` or ``discover.json``): final coverage,
  archive cells and goal-model feasibility per configuration, and ``figures/`` with one
  seed's ``exploration.png`` and ``goal_space.png`` per configuration;
- ``report.md``, which embeds all of the above.

Every file is written atomically, so an interrupted report never leaves a half-written one.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import itertools
import json
import math
import os
import re
import shutil
import sys
import tempfile
import warnings
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import yaml  # noqa: E402
from omegaconf import OmegaConf  # noqa: E402
from omegaconf.errors import OmegaConfBaseException  # noqa: E402
from scipy.stats import bootstrap, false_discovery_control, mannwhitneyu  # noqa: E402

from agrl.artifacts import read_csv, write_csv, write_json, write_text  # noqa: E402
from agrl.envs.plotting import save_figure  # noqa: E402

BAD_INPUT = 2  # exit status of unusable input, as argparse and the other stages use
CONFIG_FILE = "config.yaml"
METRICS_FILE = "metrics.csv"
# Keys that tell replicates apart without changing the experiment.
# Keys that say where or how a run ran, not what it computes.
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
FINAL_METRICS = ("success", "final_distance_median", "sum_sq_error")  # in every report
OPTIONAL_METRICS = ("waypoints_success",)  # in reports where a run has them
TESTED_METRICS = ("success", "sum_sq_error")
METRIC_TITLES = {
    "success": "success rate",
    "final_distance_median": "final distance (median)",
    "sum_sq_error": "sum of squared errors",
    "waypoints_success": "success following waypoints",
}
MIN_TEST_RUNS = 3  # below this a Mann-Whitney p-value says nothing
SIGNIFICANCE_LEVEL = 0.05  # a difference is significant below this adjusted p-value
# The false discovery rate is controlled over every test of one report: a reader scans the
# whole table for significant differences, so the share of false ones among all the report
# calls significant is what needs bounding, whatever the number of metrics tested.
FDR_FAMILY = "all Mann-Whitney U tests of this report (every tested metric, every pair)"
MIN_BOOTSTRAP_RUNS = 5  # below this the report gives the range, not a bootstrap interval
BOOTSTRAP_METHOD = "percentile"  # scipy.stats.bootstrap's method
BOOTSTRAP_RESAMPLES = 10_000
BOOTSTRAP_SEED = 0
RUN_FIGURES = ("exploration.png", "goal_space.png")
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
        exploration: final ``coverage`` and ``cells`` of ``coverage.csv`` and the numbers
            of ``discover.json``, when present.
    """

    path: Path
    seed: int | None
    config: dict[str, Any]
    curves: dict[str, tuple[np.ndarray, np.ndarray]]
    final: dict[str, float]
    env_steps: int | None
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


@dataclass(frozen=True)
class Curve:
    """Median and 25-75th percentile band of one metric over a configuration's runs.

    Runs evaluated at different env steps are linearly interpolated onto the union of their
    steps, each only within its own evaluated range; ``n`` counts the runs at each step.
    """

    steps: np.ndarray
    median: np.ndarray
    q25: np.ndarray
    q75: np.ndarray
    n: np.ndarray


@dataclass(frozen=True)
class FinalStats:
    """Final performance of one configuration on one metric (over its runs' values).

    Median, quartiles, mean, minimum and maximum are NaN when no run has the metric.

    Attributes:
        minimum, maximum: the range of the values, the interval the report gives below
            :data:`MIN_BOOTSTRAP_RUNS` runs.
        ci95_low, ci95_high: 95% confidence interval of the mean from
            :func:`bootstrap_mean_ci`; ``None`` below :data:`MIN_BOOTSTRAP_RUNS` runs,
            where a bootstrap of so few values mostly reproduces their range.
    """

    configuration: str
    metric: str
    n: int
    median: float
    q25: float
    q75: float
    mean: float
    minimum: float
    maximum: float
    ci95_low: float | None
    ci95_high: float | None

    @property
    def has_ci(self) -> bool:
        """Whether the bootstrap interval was computed (at least :data:`MIN_BOOTSTRAP_RUNS`)."""
        return self.ci95_low is not None and self.ci95_high is not None


@dataclass(frozen=True)
class MannWhitney:
    """Two-sided Mann-Whitney U test of ``configuration_a`` against ``configuration_b``.

    ``u`` is the statistic of the first sample (scipy's); ``u``, ``p_value`` and
    ``p_adjusted`` are ``None`` and ``note`` says "n too small" when a side has fewer than
    :data:`MIN_TEST_RUNS` runs.

    Attributes:
        p_value: the test's own (raw) p-value.
        p_adjusted: the Benjamini-Hochberg adjusted p-value over the report's family of
            tests (:func:`adjust_p_values`); ``None`` until adjusted.
    """

    metric: str
    configuration_a: str
    configuration_b: str
    n1: int
    n2: int
    u: float | None
    p_value: float | None
    note: str
    p_adjusted: float | None = None

    @property
    def significant(self) -> bool:
        """Whether the adjusted p-value is below :data:`SIGNIFICANCE_LEVEL`."""
        return self.p_adjusted is not None and self.p_adjusted < SIGNIFICANCE_LEVEL


@dataclass(frozen=True)
class ExplorationStats:
    """Median exploration and goal-space numbers of one configuration (``None``: no run has it).

    Attributes:
        coverage: final share of the valid space the archive covers (``coverage.csv``).
        cells: final archive cells (``coverage.csv``).
        feasibility: share of decoded prior samples that are valid (``discover.json``).
        goal_coverage: share of the valid space the decoded samples cover (``discover.json``).
        archive_recall: share of the explored space the goal generator reaches.
        reconstruction_error: the goal model's mean reconstruction distance.
    """

    configuration: str
    n: int
    coverage: float | None
    cells: float | None
    feasibility: float | None
    goal_coverage: float | None
    archive_recall: float | None
    reconstruction_error: float | None


# discover.json keys read into Run.exploration, as named in ExplorationStats.
DISCOVER_KEYS = {
    "feasibility": "feasibility",
    "coverage": "goal_coverage",
    "archive_recall": "archive_recall",
    "reconstruction_error": "reconstruction_error",
}
EXPLORATION_FIELDS = ("coverage", "cells", *DISCOVER_KEYS.values())


@dataclass(frozen=True)
class Report:
    """What :func:`run_report` read and wrote.

    Attributes:
        out_dir: the report folder.
        configurations: the configurations, by label.
        curves: ``(label, metric)`` -> the configuration's learning curve of that metric.
        final: final performance, per configuration and metric.
        tests: pairwise Mann-Whitney U tests, their p-values adjusted over all of them.
        exploration: exploration summaries (empty when no run has exploration outputs).
        skipped: run directories left out (no ``metrics.csv``).
        files: every file written.
    """

    out_dir: Path
    configurations: tuple[Configuration, ...]
    curves: dict[tuple[str, str], Curve]
    final: tuple[FinalStats, ...]
    tests: tuple[MannWhitney, ...]
    exploration: tuple[ExplorationStats, ...]
    skipped: tuple[Path, ...]
    files: tuple[Path, ...] = ()


# ---------------------------------------------------------------------------- reading runs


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


def _read_metrics(path: Path) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    rows = _rows(path)
    if not rows:
        raise ReportError(f"{path}: no evaluation rows (the run has no metrics)")
    if "env_steps" not in rows[0]:
        raise ReportError(f"{path}: no 'env_steps' column, not an agrl metrics.csv")
    steps = np.array([_float(r["env_steps"], path, "env_steps") for r in rows])
    columns = {
        metric: np.array([_float(r.get(column), path, column) for r in rows])
        for metric, (column, _) in METRIC_SOURCES.items()
    }
    return steps, columns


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


def read_run(run_dir: str | Path) -> Run:
    """Reads one run directory (which must hold ``metrics.csv``).

    Raises:
        ReportError: a file of the run is unreadable or the run has no metrics.
    """
    run_dir = Path(run_dir)
    config = _read_config(run_dir)
    steps, columns = _read_metrics(run_dir / METRICS_FILE)
    curves = {}
    final: dict[str, float] = {}
    env_steps: float = steps[-1]
    for metric, values in columns.items():
        keep = np.isfinite(steps) & np.isfinite(values)
        curves[metric] = (steps[keep], values[keep])
        if keep.any():
            final[metric] = float(values[keep][-1])
    eval_json = run_dir / "eval.json"
    if eval_json.is_file():
        data = _read_json(eval_json)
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
        exploration=_read_exploration(run_dir),
    )


# ------------------------------------------------------------------------------ grouping


def _canonical(value: Any) -> str:
    return "<missing>" if value is _MISSING else json.dumps(value, sort_keys=True, default=str)


def _show(value: Any) -> str:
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
        ", ".join(f"{k}={_show(g[k])}" for k in keys if g[k] is not _MISSING) or "all runs"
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
            f"{k}={_show(g[k])}"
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
            configurations[index] = Configuration(
                configuration.label,
                f"{configuration.slug}_{index}",
                configuration.settings,
                configuration.runs,
            )
        slugs.add(configurations[index].slug)
    return configurations


# ---------------------------------------------------------------------------- statistics


def learning_curve(runs: Sequence[Run], metric: str) -> Curve:
    """Median and 25-75th percentiles of ``metric`` over ``runs`` against env steps."""
    series = [run.curves[metric] for run in runs if len(run.curves[metric][0])]
    if not series:
        empty = np.zeros(0)
        return Curve(empty, empty, empty, empty, np.zeros(0, dtype=int))
    grid = np.unique(np.concatenate([steps for steps, _ in series]))
    table = np.full((len(series), len(grid)), np.nan)
    for row, (steps, values) in zip(table, series):
        order = np.argsort(steps, kind="stable")
        inside = (grid >= steps.min()) & (grid <= steps.max())
        row[inside] = np.interp(grid[inside], steps[order], values[order])
    n = np.isfinite(table).sum(0)
    # Every grid step comes from some run, so each column has at least one value.
    q25, median, q75 = np.nanpercentile(table, [25, 50, 75], axis=0)
    return Curve(grid, median, q25, q75, n)


def bootstrap_mean_ci(
    values: Sequence[float],
    resamples: int = BOOTSTRAP_RESAMPLES,
    seed: int = BOOTSTRAP_SEED,
    level: float = 0.95,
) -> tuple[float, float]:
    """Bootstrap confidence interval of the mean of ``values``, by ``scipy.stats.bootstrap``.

    The interval is a percentile one (:data:`BOOTSTRAP_METHOD`): with the few seeds of a
    report, BCa's jackknife estimate of the acceleration is itself noisy, and BCa has no
    interval at all when the values are all equal (a success rate of 1.0 in every seed),
    while the percentile interval is then that value. The resamples are drawn from a
    generator seeded with ``seed``, so the same values always give the same interval.

    Args:
        values: the sample (e.g. one final value per seed).
        resamples: number of bootstrap resamples.
        seed: seed of the resampling generator.
        level: confidence level.

    Returns:
        ``(low, high)``; ``(nan, nan)`` for no values and ``(v, v)`` for a single value ``v``
        (every resample of one value is that value; scipy needs two).
    """
    data = np.asarray(values, dtype=float)
    if data.size == 0:
        return math.nan, math.nan
    if data.size == 1:
        return float(data[0]), float(data[0])
    result = bootstrap(
        (data,),
        np.mean,
        n_resamples=resamples,
        confidence_level=level,
        method=BOOTSTRAP_METHOD,
        rng=np.random.default_rng(seed),
    )
    interval = result.confidence_interval
    return float(interval.low), float(interval.high)


def final_values(configuration: Configuration, metric: str) -> list[float]:
    """The runs' final values of ``metric`` (runs without one are left out)."""
    return [run.final[metric] for run in configuration.runs if metric in run.final]


def final_stats(configuration: Configuration, metric: str) -> FinalStats:
    """n, median, IQR, mean, range and bootstrap CI of the mean of the final ``metric``.

    The bootstrap interval needs at least :data:`MIN_BOOTSTRAP_RUNS` runs: below that a
    resample of the few values can take only a handful of means, and the interval is little
    more than the range, presented as if it were a confidence interval.
    """
    values = np.array(final_values(configuration, metric))
    if values.size == 0:
        nan = math.nan
        return FinalStats(configuration.label, metric, 0, nan, nan, nan, nan, nan, nan, None, None)
    q25, median, q75 = np.percentile(values, [25, 50, 75])
    low, high = bootstrap_mean_ci(values) if values.size >= MIN_BOOTSTRAP_RUNS else (None, None)
    return FinalStats(
        configuration.label,
        metric,
        int(values.size),
        float(median),
        float(q25),
        float(q75),
        float(values.mean()),
        float(values.min()),
        float(values.max()),
        low,
        high,
    )


def mann_whitney(a: Configuration, b: Configuration, metric: str) -> MannWhitney:
    """Two-sided Mann-Whitney U test of the final ``metric`` of ``a`` against ``b``."""
    x, y = final_values(a, metric), final_values(b, metric)
    if min(len(x), len(y)) < MIN_TEST_RUNS:
        note = f"n too small (< {MIN_TEST_RUNS} runs a side)"
        return MannWhitney(metric, a.label, b.label, len(x), len(y), None, None, note)
    result = mannwhitneyu(x, y, alternative="two-sided")
    return MannWhitney(
        metric, a.label, b.label, len(x), len(y), float(result.statistic), float(result.pvalue), ""
    )


def adjust_p_values(tests: Sequence[MannWhitney]) -> tuple[MannWhitney, ...]:
    """Benjamini-Hochberg adjusted p-values of ``tests``, taken as one family.

    ``scipy.stats.false_discovery_control`` adjusts the p-values of all tests that have one
    together (tests with "n too small" have none and are not in the family), so rejecting
    where the adjusted p-value is below a level controls the expected share of false
    discoveries among the rejections at that level. :func:`run_report` passes every test of
    the report (:data:`FDR_FAMILY`).

    Returns:
        the tests in the same order, with ``p_adjusted`` set where ``p_value`` is.
    """
    tested = [i for i, test in enumerate(tests) if test.p_value is not None]
    adjusted = list(tests)
    if tested:
        raw = np.array([tests[i].p_value for i in tested], dtype=float)
        for i, p in zip(tested, false_discovery_control(raw, method="bh")):
            adjusted[i] = dataclasses.replace(tests[i], p_adjusted=float(p))
    return tuple(adjusted)


def exploration_stats(configuration: Configuration) -> ExplorationStats:
    """Medians of the runs' exploration and goal-space numbers."""
    medians: dict[str, float | None] = {}
    for name in EXPLORATION_FIELDS:
        values = [run.exploration[name] for run in configuration.runs if name in run.exploration]
        medians[name] = float(np.median(values)) if values else None
    return ExplorationStats(configuration.label, len(configuration.runs), **medians)


# ------------------------------------------------------------------------------- writing


def _fmt(value: float | None) -> str:
    return "–" if value is None or not math.isfinite(value) else f"{value:.4g}"


def _cell(value: float | None) -> str | float:
    return "" if value is None or not math.isfinite(value) else value


def _interval(s: FinalStats) -> str:
    """The interval cell: the bootstrap CI, or the range (and n) below enough runs."""
    if s.n == 0:
        return "–"
    if s.has_ci:
        return f"CI [{_fmt(s.ci95_low)}, {_fmt(s.ci95_high)}]"
    return f"range {_fmt(s.minimum)}–{_fmt(s.maximum)} (n={s.n})"


def _significance(t: MannWhitney) -> str:
    if t.p_adjusted is None:
        return "–"
    return "yes" if t.significant else "no"


def _md_table(header: Sequence[str], rows: Iterable[Sequence[Any]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(v).replace("|", "\\|") for v in row) + " |" for row in rows]
    return "\n".join(lines)


def _copy_atomic(source: Path, target: Path) -> Path:
    target.parent.mkdir(parents=True, exist_ok=True)
    handle, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.")
    os.close(handle)
    try:
        shutil.copyfile(source, tmp)
        os.replace(tmp, target)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)
    return target


def _plot_curves(
    path: Path,
    configurations: Sequence[Configuration],
    curves: dict[tuple[str, str], Curve],
    metrics: Sequence[str],
) -> Path:
    fig, axes = plt.subplots(1, len(metrics), figsize=(5 * len(metrics), 4))
    colours = plt.cm.tab10(np.arange(len(configurations)) % 10)
    for ax, metric in zip(axes, metrics):
        for colour, configuration in zip(colours, configurations):
            curve = curves[(configuration.label, metric)]
            if not len(curve.steps):
                continue
            name = f"{configuration.label} (n={len(configuration.runs)})"
            ax.plot(curve.steps, curve.median, color=colour, label=name)
            ax.fill_between(curve.steps, curve.q25, curve.q75, color=colour, alpha=0.25, lw=0)
        ax.set_title(METRIC_TITLES[metric])
        ax.set_xlabel("env steps")
        ax.grid(alpha=0.3)
        if metric.endswith("success"):
            ax.set_ylim(-0.02, 1.02)
    handles, names = axes[0].get_legend_handles_labels()
    if handles:
        fig.legend(handles, names, loc="lower center", ncol=min(3, len(names)), frameon=False)
        # Room under the panels for the legend rows.
        fig.subplots_adjust(bottom=0.18 + 0.06 * ((len(names) - 1) // 3))
    fig.suptitle("median over seeds, 25-75th percentile band", y=1.02)  # above the titles
    return save_figure(fig, path)


def _budget(configuration: Configuration, key: str) -> str:
    values = sorted({_show(run.config[key]) for run in configuration.runs if key in run.config})
    return " / ".join(values) or "–"


def _reached(configuration: Configuration) -> str:
    steps = [run.env_steps for run in configuration.runs if run.env_steps is not None]
    if not steps:
        return "–"
    return str(min(steps)) if min(steps) == max(steps) else f"{min(steps)}–{max(steps)}"


def _markdown(report: Report, figures: dict[str, dict[str, str]], n_runs: int) -> str:
    configurations = report.configurations
    out = [
        "# agrl report",
        "",
        f"{n_runs} runs in {len(configurations)} configurations. Curves and tables are over "
        "seeds: median and 25-75th percentiles (IQR). With at least "
        f"{MIN_BOOTSTRAP_RUNS} seeds the interval is a 95% confidence interval of the mean, "
        f"a {BOOTSTRAP_METHOD} bootstrap (`scipy.stats.bootstrap`, {BOOTSTRAP_RESAMPLES} "
        f"resamples, seed {BOOTSTRAP_SEED}); with fewer it is the range (min–max) of the "
        "seeds' values, as a bootstrap of so few values is not a reliable interval.",
        "",
        "## Configurations",
        "",
        _md_table(
            (
                "configuration",
                "seeds (n)",
                "seed values",
                "explore.env_steps",
                "learn.env_steps",
                "final eval env_steps",
            ),
            (
                (
                    c.label,
                    len(c.runs),
                    ", ".join("?" if s is None else str(s) for s in c.seeds),
                    _budget(c, "explore.env_steps"),
                    _budget(c, "learn.env_steps"),
                    _reached(c),
                )
                for c in configurations
            ),
        ),
        "",
    ]
    if report.skipped:
        out += ["Skipped (no metrics.csv): " + ", ".join(f"`{p}`" for p in report.skipped), ""]
    out += ["## Learning curves", "", "![learning curves](learning_curves.png)", ""]
    out += ["## Final performance", "", "From `eval.json` (else the last `metrics.csv` row).", ""]
    for metric in dict.fromkeys(s.metric for s in report.final):
        rows = [s for s in report.final if s.metric == metric]
        out += [
            f"### {METRIC_TITLES[metric]} (`{metric}`)",
            "",
            _md_table(
                (
                    "configuration",
                    "n",
                    "median",
                    "IQR (25th, 75th)",
                    "mean",
                    f"95% CI of the mean (n ≥ {MIN_BOOTSTRAP_RUNS}) or range (n < "
                    f"{MIN_BOOTSTRAP_RUNS})",
                ),
                (
                    (
                        s.configuration,
                        s.n,
                        _fmt(s.median),
                        f"{_fmt(s.q25)}, {_fmt(s.q75)}",
                        _fmt(s.mean),
                        _interval(s),
                    )
                    for s in rows
                ),
            ),
            "",
        ]
    out += ["## Mann-Whitney U tests (two-sided, final values)", ""]
    if report.tests:
        family = sum(t.p_adjusted is not None for t in report.tests)
        out += [
            "The p-values are corrected for multiple comparisons with the Benjamini-Hochberg "
            "procedure (`scipy.stats.false_discovery_control`), controlling the false "
            f"discovery rate over one family: {FDR_FAMILY}, {family} tests here (tests with "
            "too few runs have no p-value and are not in it). A difference is significant "
            f"when its adjusted p-value is below {SIGNIFICANCE_LEVEL}; the raw p-value is "
            "shown for reference only.",
            "",
            _md_table(
                (
                    "metric",
                    "configuration A",
                    "configuration B",
                    "n1",
                    "n2",
                    "U",
                    "raw p",
                    "BH-adjusted p",
                    f"significant (adjusted p < {SIGNIFICANCE_LEVEL})",
                ),
                (
                    (
                        t.metric,
                        t.configuration_a,
                        t.configuration_b,
                        t.n1,
                        t.n2,
                        _fmt(t.u),
                        t.note or _fmt(t.p_value),
                        t.note or _fmt(t.p_adjusted),
                        _significance(t),
                    )
                    for t in report.tests
                ),
            ),
            "",
        ]
    else:
        out += ["A single configuration: nothing to compare.", ""]
    if report.exploration:
        out += [
            "## Exploration and goal space",
            "",
            "Medians over seeds: archive coverage and cells (`coverage.csv`, last row), "
            "feasibility, coverage and archive recall of decoded prior samples, "
            "reconstruction error (`discover.json`).",
            "",
            _md_table(
                (
                    "configuration",
                    "n",
                    "coverage",
                    "archive cells",
                    "feasibility",
                    "goal coverage",
                    "archive recall",
                    "reconstruction error",
                ),
                (
                    (e.configuration, e.n, *(_fmt(getattr(e, f)) for f in EXPLORATION_FIELDS))
                    for e in report.exploration
                ),
            ),
            "",
        ]
    if figures:
        out += ["## Figures of one seed per configuration", ""]
        for label, files in figures.items():
            out += [f"### {label}", ""]
            out += [f"![{label}: {name}]({rel})" for name, rel in files.items()] + [""]
    return "\n".join(out)


def run_report(
    paths: Sequence[str | Path], out_dir: str | Path, group_by: Sequence[str] | None = None
) -> Report:
    """Reads the run directories in or under ``paths`` and writes the report to ``out_dir``.

    Runs without ``metrics.csv`` are skipped with a warning naming them.

    Args:
        paths: run directories and folders holding run directories (e.g. Hydra sweeps).
        out_dir: the report folder (created).
        group_by: config keys that define a configuration; default: every key that differs
            between the runs, except :data:`IGNORED_KEYS`.

    Returns:
        what was read, computed and written.

    Raises:
        ReportError: no run directory, no run with metrics, or an unreadable run file.

    Example:
        >>> report = run_report(["multirun/2025-01-01_00-00-00"], "report",
        ...                     group_by=["goal_space.kind"])  # doctest: +SKIP
        >>> [(c.label, len(c.runs)) for c in report.configurations]  # doctest: +SKIP
        [('goal_space.kind=vae', 5), ('goal_space.kind=vqvae', 5)]
    """
    out_dir = Path(out_dir)
    runs, skipped = [], []
    for run_dir in find_run_dirs(paths):
        if not (run_dir / METRICS_FILE).is_file():
            warnings.warn(f"skipping {run_dir}: no {METRICS_FILE}", stacklevel=2)
            skipped.append(run_dir)
            continue
        runs.append(read_run(run_dir))
    if not runs:
        raise ReportError(f"no run with {METRICS_FILE} in " + ", ".join(map(str, paths)))
    configurations = group_runs(runs, group_by)
    optional = [m for m in OPTIONAL_METRICS if any(m in run.final for run in runs)]
    metrics = (*FINAL_METRICS, *optional)
    curves = {
        (c.label, metric): learning_curve(c.runs, metric)
        for c in configurations
        for metric in metrics
    }
    final = tuple(final_stats(c, m) for c in configurations for m in metrics)
    tests = adjust_p_values(
        [
            mann_whitney(a, b, metric)
            for metric in (*TESTED_METRICS, *optional)
            for a, b in itertools.combinations(configurations, 2)
        ]
    )
    has_exploration = any(run.exploration for run in runs)
    exploration = tuple(exploration_stats(c) for c in configurations) if has_exploration else ()

    files = [_plot_curves(out_dir / "learning_curves.png", configurations, curves, metrics)]
    files.append(
        write_csv(
            out_dir / "final_performance.csv",
            (
                "configuration",
                "metric",
                "n",
                "median",
                "q25",
                "q75",
                "mean",
                "min",
                "max",
                "ci95_low",
                "ci95_high",
            ),
            (
                (
                    s.configuration,
                    s.metric,
                    s.n,
                    *(
                        _cell(v)
                        for v in (
                            s.median,
                            s.q25,
                            s.q75,
                            s.mean,
                            s.minimum,
                            s.maximum,
                            s.ci95_low,
                            s.ci95_high,
                        )
                    ),
                )
                for s in final
            ),
        )
    )
    files.append(
        write_csv(
            out_dir / "mann_whitney.csv",
            (
                "metric",
                "configuration_a",
                "configuration_b",
                "n1",
                "n2",
                "U",
                "p_value",
                "p_adjusted",
                "significant",
                "note",
            ),
            (
                (
                    t.metric,
                    t.configuration_a,
                    t.configuration_b,
                    t.n1,
                    t.n2,
                    _cell(t.u),
                    _cell(t.p_value),
                    _cell(t.p_adjusted),
                    "" if t.p_adjusted is None else t.significant,
                    t.note,
                )
                for t in tests
            ),
        )
    )
    files.append(
        write_json(
            out_dir / "mann_whitney.json",
            {
                "test": "two-sided Mann-Whitney U (scipy.stats.mannwhitneyu)",
                "correction": "Benjamini-Hochberg (scipy.stats.false_discovery_control)",
                "family": FDR_FAMILY,
                "family_size": sum(t.p_adjusted is not None for t in tests),
                "significance_level": SIGNIFICANCE_LEVEL,
                "significant_uses": "p_adjusted",
                "tests": [
                    {
                        **dataclasses.asdict(t),
                        "significant": None if t.p_adjusted is None else t.significant,
                    }
                    for t in tests
                ],
            },
        )
    )
    if exploration:
        files.append(
            write_csv(
                out_dir / "exploration.csv",
                ("configuration", "n", *EXPLORATION_FIELDS),
                (
                    (e.configuration, e.n, *(_cell(getattr(e, f)) for f in EXPLORATION_FIELDS))
                    for e in exploration
                ),
            )
        )
    figures: dict[str, dict[str, str]] = {}
    for configuration in configurations:
        for name in RUN_FIGURES:
            source = next(
                (r.path / name for r in configuration.runs if (r.path / name).is_file()), None
            )
            if source is None:
                continue
            relative = f"figures/{configuration.slug}_{name}"
            files.append(_copy_atomic(source, out_dir / relative))
            figures.setdefault(configuration.label, {})[f"{name} ({source.parent.name})"] = relative
    files.append(
        write_json(
            out_dir / "configurations.json",
            {
                c.label: {
                    "settings": {k: _show(v) for k, v in c.settings.items()},
                    "runs": [str(r.path) for r in c.runs],
                    "seeds": c.seeds,
                }
                for c in configurations
            },
        )
    )
    report = Report(
        out_dir, tuple(configurations), curves, final, tests, exploration, tuple(skipped)
    )
    files.append(write_text(out_dir / "report.md", _markdown(report, figures, len(runs))))
    return dataclasses.replace(report, files=tuple(files))


# ----------------------------------------------------------------------------------- CLI


def main_report(argv: list[str]) -> int:
    """``agrl report RUNS_DIR... [--out DIR] [--group-by KEY ...]``; returns the exit status."""
    parser = argparse.ArgumentParser(
        prog="agrl report",
        description="Learning curves, final-performance tables and tests over run directories.",
    )
    parser.add_argument(
        "runs",
        nargs="+",
        type=Path,
        metavar="RUNS_DIR",
        help="run directories, or folders holding them (e.g. a Hydra multirun sweep)",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        metavar="DIR",
        help="report folder (default: report/ beside the first RUNS_DIR)",
    )
    parser.add_argument(
        "--group-by",
        nargs="+",
        default=None,
        metavar="KEY",
        help="config keys defining a configuration (default: the keys that differ)",
    )
    try:
        args = parser.parse_args(argv)
    except SystemExit as exit_:  # --help, or a bad command line (argparse says why)
        return exit_.code if isinstance(exit_.code, int) else BAD_INPUT
    out_dir = args.out or args.runs[0].resolve().parent / "report"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            report = run_report(args.runs, out_dir, args.group_by)
        except ReportError as error:
            print(f"agrl report: error: {error}", file=sys.stderr)
            return BAD_INPUT
        finally:
            for warning in caught:
                print(f"agrl report: warning: {warning.message}", file=sys.stderr)
    n_runs = sum(len(c.runs) for c in report.configurations)
    print(
        f"report: {out_dir / 'report.md'} ({n_runs} runs, "
        f"{len(report.configurations)} configurations)"
    )
    for configuration in report.configurations:
        print(f"  {configuration.label}: {len(configuration.runs)} seeds")
    return 0
