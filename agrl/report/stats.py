"""Statistics over configurations: learning curves (median and 25-75th percentiles over
seeds), final performance with bootstrap confidence intervals, pairwise Mann-Whitney U tests
with Benjamini-Hochberg adjusted p-values, and exploration summaries."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.stats import bootstrap, false_discovery_control, mannwhitneyu

from agrl.report.runs import DISCOVER_KEYS, Configuration, Run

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
EXPLORATION_FIELDS = ("coverage", "cells", *DISCOVER_KEYS.values())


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


def family_size(tests: Sequence[MannWhitney]) -> int:
    """How many of ``tests`` are in the family :func:`adjust_p_values` adjusted over."""
    return sum(t.p_adjusted is not None for t in tests)


def exploration_stats(configuration: Configuration) -> ExplorationStats:
    """Medians of the runs' exploration and goal-space numbers."""
    medians: dict[str, float | None] = {}
    for name in EXPLORATION_FIELDS:
        values = [run.exploration[name] for run in configuration.runs if name in run.exploration]
        medians[name] = float(np.median(values)) if values else None
    return ExplorationStats(configuration.label, len(configuration.runs), **medians)
