"""The report's ``report.md``: configurations, learning curves, final-performance tables,
Mann-Whitney U tests, exploration summaries and run figures."""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING, Any

from agrl.report.runs import Configuration, show_value
from agrl.report.stats import (
    BOOTSTRAP_METHOD,
    BOOTSTRAP_RESAMPLES,
    BOOTSTRAP_SEED,
    EXPLORATION_FIELDS,
    FDR_FAMILY,
    METRIC_TITLES,
    MIN_BOOTSTRAP_RUNS,
    SIGNIFICANCE_LEVEL,
    FinalStats,
    MannWhitney,
    family_size,
)

if TYPE_CHECKING:
    from agrl.report.cli import Report


def _fmt(value: float | None) -> str:
    return "–" if value is None or not math.isfinite(value) else f"{value:.4g}"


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


def _budget(configuration: Configuration, key: str) -> str:
    values = sorted(
        {show_value(run.config[key]) for run in configuration.runs if key in run.config}
    )
    return " / ".join(values) or "–"


def _reached(configuration: Configuration) -> str:
    steps = [run.env_steps for run in configuration.runs if run.env_steps is not None]
    if not steps:
        return "–"
    return str(min(steps)) if min(steps) == max(steps) else f"{min(steps)}–{max(steps)}"


def _minutes(configuration: Configuration) -> str:
    minutes = [run.seconds / 60 for run in configuration.runs if run.seconds is not None]
    if not minutes:
        return "–"
    low, high = min(minutes), max(minutes)
    return f"{low:.1f}" if round(low, 1) == round(high, 1) else f"{low:.1f}–{high:.1f}"


def report_markdown(report: Report, figures: dict[str, dict[str, str]], n_runs: int) -> str:
    """The text of ``report.md``.

    Args:
        report: what the report computed (its ``files`` are not read).
        figures: per configuration label, each run figure's caption -> its relative path.
        n_runs: the number of runs read.
    """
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
                "training minutes",
            ),
            (
                (
                    c.label,
                    len(c.runs),
                    ", ".join("?" if s is None else str(s) for s in c.seeds),
                    _budget(c, "explore.env_steps"),
                    _budget(c, "learn.env_steps"),
                    _reached(c),
                    _minutes(c),
                )
                for c in configurations
            ),
        ),
        "",
    ]
    if report.skipped:
        out += ["Skipped (no metrics.csv): " + ", ".join(f"`{p}`" for p in report.skipped), ""]
    out += ["## Learning curves", "", "![learning curves](learning_curves.png)", ""]
    source = (
        "From `eval.json` (else the last `metrics.csv` row)."
        if report.at_steps is None
        else f"Each run as it stood at {report.at_steps} env steps: its last evaluation by then."
    )
    out += ["## Final performance", "", source, ""]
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
        family = family_size(report.tests)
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
