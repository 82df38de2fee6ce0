"""The report command: :func:`run_report` reads runs, computes the statistics and writes
every file of the report; :func:`main_report` is its command line."""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import logging
import math
import os
import sys
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from agrl.artifacts import write_csv, write_json, write_text
from agrl.report.figures import copy_run_figures, plot_learning_curves
from agrl.report.markdown import report_markdown
from agrl.report.runs import (
    METRICS_FILE,
    Configuration,
    ReportError,
    find_run_dirs,
    group_runs,
    read_run,
    show_value,
)
from agrl.report.stats import (
    EXPLORATION_FIELDS,
    FDR_FAMILY,
    FINAL_METRICS,
    OPTIONAL_METRICS,
    SIGNIFICANCE_LEVEL,
    TESTED_METRICS,
    Curve,
    ExplorationStats,
    FinalStats,
    MannWhitney,
    adjust_p_values,
    exploration_stats,
    family_size,
    final_stats,
    learning_curve,
    mann_whitney,
)

log = logging.getLogger(__name__)

BAD_INPUT = 2  # exit status of unusable input, as argparse and the other stages use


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
        at_steps: the env steps the runs were read at (``None``: whole runs).
    """

    out_dir: Path
    configurations: tuple[Configuration, ...]
    curves: dict[tuple[str, str], Curve]
    final: tuple[FinalStats, ...]
    tests: tuple[MannWhitney, ...]
    exploration: tuple[ExplorationStats, ...]
    skipped: tuple[Path, ...]
    files: tuple[Path, ...] = ()
    at_steps: int | None = None


def _cell(value: float | None) -> str | float:
    return "" if value is None or not math.isfinite(value) else value


def run_report(
    paths: Sequence[str | Path],
    out_dir: str | Path,
    group_by: Sequence[str] | None = None,
    at_steps: int | None = None,
) -> Report:
    """Reads the run directories in or under ``paths`` and writes the report to ``out_dir``.

    Runs without ``metrics.csv`` are skipped with a warning naming them.

    Args:
        paths: run directories and folders holding run directories (e.g. Hydra sweeps).
        out_dir: the report folder (created).
        group_by: config keys that define a configuration; default: every key that differs
            between the runs, except :data:`IGNORED_KEYS`.
        at_steps: every run as it stood after this many env steps (its evaluations up to
            then), e.g. runs of a longer budget beside shorter ones; ``None``: whole runs.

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
        runs.append(read_run(run_dir, at_steps))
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

    files = [plot_learning_curves(out_dir / "learning_curves.png", configurations, curves, metrics)]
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
                "family_size": family_size(tests),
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
    figure_files, figures = copy_run_figures(configurations, out_dir)
    files += figure_files
    files.append(
        write_json(
            out_dir / "configurations.json",
            {
                c.label: {
                    "settings": {k: show_value(v) for k, v in c.settings.items()},
                    # relative to the report: no path of the machine that wrote it
                    "runs": [os.path.relpath(r.path, out_dir.resolve()) for r in c.runs],
                    "seeds": c.seeds,
                }
                for c in configurations
            },
        )
    )
    report = Report(
        out_dir,
        tuple(configurations),
        curves,
        final,
        tests,
        exploration,
        tuple(skipped),
        at_steps=at_steps,
    )
    files.append(write_text(out_dir / "report.md", report_markdown(report, figures, len(runs))))
    return dataclasses.replace(report, files=tuple(files))


def main_report(argv: list[str]) -> int:
    """``agrl report RUNS_DIR... [--out DIR] [--at-steps N] [--group-by KEY ...]``; returns the
    exit status."""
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
        "--at-steps",
        type=int,
        default=None,
        metavar="N",
        help="each run as it stood after N env steps: its evaluations up to N, the last final",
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
            report = run_report(args.runs, out_dir, args.group_by, args.at_steps)
        except ReportError as error:
            print(f"agrl report: error: {error}", file=sys.stderr)
            return BAD_INPUT
        finally:
            for warning in caught:
                print(f"agrl report: warning: {warning.message}", file=sys.stderr)
    n_runs = sum(len(c.runs) for c in report.configurations)
    log.info(
        "report: %s (%d runs, %d configurations)",
        out_dir / "report.md",
        n_runs,
        len(report.configurations),
    )
    for configuration in report.configurations:
        log.info("  %s: %d seeds", configuration.label, len(configuration.runs))
    return 0
