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

The package: :mod:`agrl.report.runs` reads and groups runs, :mod:`agrl.report.stats`
computes, :mod:`agrl.report.figures` and :mod:`agrl.report.markdown` draw and write, and
:mod:`agrl.report.cli` runs it all (:func:`run_report`) from the command line
(:func:`main_report`).
"""

from agrl.report.cli import BAD_INPUT, Report, main_report, run_report
from agrl.report.figures import RUN_FIGURES
from agrl.report.runs import (
    CONFIG_FILE,
    DISCOVER_KEYS,
    IGNORED_KEYS,
    LABEL_KEYS,
    METRIC_SOURCES,
    METRICS_FILE,
    Configuration,
    ReportError,
    Run,
    find_run_dirs,
    group_runs,
    read_run,
)
from agrl.report.stats import (
    BOOTSTRAP_METHOD,
    BOOTSTRAP_RESAMPLES,
    BOOTSTRAP_SEED,
    EXPLORATION_FIELDS,
    FDR_FAMILY,
    FINAL_METRICS,
    METRIC_TITLES,
    MIN_BOOTSTRAP_RUNS,
    MIN_TEST_RUNS,
    OPTIONAL_METRICS,
    SIGNIFICANCE_LEVEL,
    TESTED_METRICS,
    Curve,
    ExplorationStats,
    FinalStats,
    MannWhitney,
    adjust_p_values,
    bootstrap_mean_ci,
    exploration_stats,
    final_stats,
    final_values,
    learning_curve,
    mann_whitney,
)

__all__ = [
    "BAD_INPUT",
    "BOOTSTRAP_METHOD",
    "BOOTSTRAP_RESAMPLES",
    "BOOTSTRAP_SEED",
    "CONFIG_FILE",
    "DISCOVER_KEYS",
    "EXPLORATION_FIELDS",
    "FDR_FAMILY",
    "FINAL_METRICS",
    "IGNORED_KEYS",
    "LABEL_KEYS",
    "METRICS_FILE",
    "METRIC_SOURCES",
    "METRIC_TITLES",
    "MIN_BOOTSTRAP_RUNS",
    "MIN_TEST_RUNS",
    "OPTIONAL_METRICS",
    "RUN_FIGURES",
    "SIGNIFICANCE_LEVEL",
    "TESTED_METRICS",
    "Configuration",
    "Curve",
    "ExplorationStats",
    "FinalStats",
    "MannWhitney",
    "Report",
    "ReportError",
    "Run",
    "adjust_p_values",
    "bootstrap_mean_ci",
    "exploration_stats",
    "final_stats",
    "final_values",
    "find_run_dirs",
    "group_runs",
    "learning_curve",
    "main_report",
    "mann_whitney",
    "read_run",
    "run_report",
]
