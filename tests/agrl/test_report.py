"""Tests of ``agrl report`` on fake run directories holding the contract files."""

import csv
import json
from pathlib import Path

import numpy as np
import pytest
import scipy.stats
from omegaconf import OmegaConf

from agrl.cli import main
from agrl.report import (
    BAD_INPUT,
    MannWhitney,
    ReportError,
    adjust_p_values,
    bootstrap_mean_ci,
    find_run_dirs,
    main_report,
    run_report,
)

HEADER = [
    *("env_steps", "updates", "seconds", "eval/success", "eval/final_distance_mean"),
    *("eval/final_distance_median", "eval/sum_sq_error", "train/loss_qvalue"),
    *("train/loss_actor", "train/q_value", "train/reward", "charts/SPS"),
]
# Final numbers per configuration (one per seed).
SUCCESS = {"vae": [0.9, 0.8, 0.7], "vqvae": [0.2, 0.3, 0.1]}
SSE = {"vae": [1.0, 2.0, 3.0], "vqvae": [10.0, 30.0, 20.0]}
DISTANCE = {"vae": [5.0, 6.0, 7.0], "vqvae": [40.0, 50.0, 60.0]}
# Five seeds of three configurations. On success, ae-vae has a raw p-value of 2/63 (U = 2)
# that the adjustment over the report's six tests lifts above 0.05; the other two pairs are
# fully separated (p = 2/252).
SUCCESS_5 = {
    "ae": [0.7, 0.77, 0.6, 0.76, 0.65],
    "vae": [0.9, 0.85, 0.8, 0.95, 0.75],
    "vqvae": [0.2, 0.3, 0.1, 0.25, 0.15],
}
SSE_5 = {"ae": [3.0, 6.0, 2.0, 8.0, 5.0], "vae": [1.0, 2.0, 3.0, 4.0, 5.0]}
SSE_5["vqvae"] = [4.0, 7.0, 1.0, 6.0, 3.0]


def write_run(
    run_dir,
    seed,
    goal_space="vae",
    reward="mse",
    steps=(0, 1000, 2000),
    success=(0.0, 0.5, 0.8),
    sse=(9.0, 5.0, 2.0),
    distance=(90.0, 50.0, 20.0),
    eval_json=None,
    exploration=True,
    seconds=None,
):
    """A run directory with the contract files; ``eval_json`` overrides the final row."""
    run_dir.mkdir(parents=True)
    goal = {"kind": goal_space, "train": {"epochs": 10}}
    if goal_space == "vqvae":  # a derived key only one configuration has
        goal["model"] = {"num_codes": 10}
    config = {
        "seed": seed,
        "run_dir": str(run_dir),
        "device": "cpu",
        "reward": reward,
        "env": {"name": "diffdrive", "map": "dots", "start": [500.0, 500.0, 0.0]},
        "explore": {"kind": "go_explore", "selection": "frontier", "env_steps": 5000},
        "goal_space": goal,
        "learn": {"env_steps": steps[-1]},
    }
    OmegaConf.save(OmegaConf.create(config), run_dir / "config.yaml")
    with open(run_dir / "metrics.csv", "w", newline="") as file:
        writer = csv.writer(file)
        writer.writerow(HEADER)
        for i, step in enumerate(steps):
            row = {"env_steps": step, "eval/success": success[i], "eval/sum_sq_error": sse[i]}
            row["eval/final_distance_median"] = distance[i]
            if seconds is not None:
                row["seconds"] = seconds[i]
            writer.writerow([row.get(key, "") for key in HEADER])
    if eval_json is not None:
        data = {"final_distance_mean": 0.0, "n_targets": 200, "env_steps": steps[-1]}
        (run_dir / "eval.json").write_text(json.dumps({**data, **eval_json}))
    if exploration:
        (run_dir / "coverage.csv").write_text(
            f"env_steps,cells,coverage\n0,1,0.01\n5000,{100 + seed},{0.5 + seed / 100}\n"
        )
        (run_dir / "discover.json").write_text(json.dumps({"feasibility": 0.9, "kind": "vae"}))
        (run_dir / "exploration.png").write_bytes(b"\x89PNG fake exploration")
    return run_dir


def two_configurations(root, seeds=(0, 1, 2)):
    """vae and vqvae x ``seeds``, final numbers from SUCCESS/SSE/DISTANCE in eval.json."""
    for space in ("vae", "vqvae"):
        for i, seed in enumerate(seeds):
            final = {
                "success": SUCCESS[space][i],
                "sum_sq_error": SSE[space][i],
                "final_distance_median": DISTANCE[space][i],
            }
            write_run(root / f"{space}_{seed}", seed, space, eval_json=final)
    return root


def configurations(root, success, sse):
    """One run per configuration and seed, final numbers from ``success`` and ``sse``."""
    for space, values in success.items():
        for seed, (value, error) in enumerate(zip(values, sse[space])):
            final = {"success": value, "sum_sq_error": error, "final_distance_median": 1.0}
            write_run(root / f"{space}_{seed}", seed, space, eval_json=final, exploration=False)
    return root


def scipy_percentile_ci(values, seed=0):
    """scipy's percentile bootstrap CI of the mean with the report's settings."""
    result = scipy.stats.bootstrap(
        (np.asarray(values),),
        np.mean,
        n_resamples=10_000,
        confidence_level=0.95,
        method="percentile",
        rng=np.random.default_rng(seed),
    )
    return result.confidence_interval.low, result.confidence_interval.high


def stats(report, label, metric):
    (found,) = [s for s in report.final if s.configuration == label and s.metric == metric]
    return found


def test_grouping_statistics_tests_and_outputs(tmp_path):
    report = run_report([two_configurations(tmp_path / "runs")], tmp_path / "out")
    labels = [c.label for c in report.configurations]
    # goal_space.model.num_codes differs too, but the label needs only the kind.
    assert labels == ["goal_space.kind=vae", "goal_space.kind=vqvae"]
    assert [c.seeds for c in report.configurations] == [[0, 1, 2], [0, 1, 2]]

    success = stats(report, "goal_space.kind=vae", "success")
    assert success.n == 3
    assert success.median == pytest.approx(0.8)
    assert (success.q25, success.q75) == (pytest.approx(0.75), pytest.approx(0.85))
    assert success.mean == pytest.approx(0.8)
    # Three seeds: the range, no bootstrap interval.
    assert (success.minimum, success.maximum) == (pytest.approx(0.7), pytest.approx(0.9))
    assert success.ci95_low is None and success.ci95_high is None
    assert stats(report, "goal_space.kind=vqvae", "sum_sq_error").median == pytest.approx(20.0)
    distance = stats(report, "goal_space.kind=vqvae", "final_distance_median")
    assert distance.median == pytest.approx(50.0)

    for test in report.tests:
        key = {"success": SUCCESS, "sum_sq_error": SSE}[test.metric]
        expected = scipy.stats.mannwhitneyu(key["vae"], key["vqvae"], alternative="two-sided")
        assert test.configuration_a == "goal_space.kind=vae" and (test.n1, test.n2) == (3, 3)
        assert test.u == pytest.approx(expected.statistic)
        assert test.p_value == pytest.approx(expected.pvalue)
    assert {t.metric for t in report.tests} == {"success", "sum_sq_error"}
    # Both tests have p = 0.1, the smallest two-sided p-value of 3 against 3 runs.
    assert [t.p_adjusted for t in report.tests] == [pytest.approx(0.1)] * 2
    assert not any(t.significant for t in report.tests)

    (vae, _) = report.exploration
    assert vae.coverage == pytest.approx(0.51) and vae.cells == 101 and vae.feasibility == 0.9
    out = tmp_path / "out"
    for name in ("learning_curves.png", "final_performance.csv", "mann_whitney.csv"):
        assert (out / name).stat().st_size > 0
    assert (out / "learning_curves.png").read_bytes()[:4] == b"\x89PNG"
    assert (
        (out / "figures/goal_space.kind_vae_exploration.png").read_bytes().endswith(b"exploration")
    )
    rows = list(csv.DictReader((out / "final_performance.csv").read_text().splitlines()))
    assert len(rows) == 6 and float(rows[0]["median"]) == pytest.approx(0.8)
    assert (rows[0]["min"], rows[0]["max"], rows[0]["ci95_low"]) == ("0.7", "0.9", "")
    markdown = (out / "report.md").read_text()
    assert all(label in markdown for label in labels)
    assert "![learning curves](learning_curves.png)" in markdown
    assert "| goal_space.kind=vqvae | 3 | 0, 1, 2 |" in markdown  # the seed count
    assert "n too small" not in markdown
    assert "figures/goal_space.kind_vqvae_exploration.png" in markdown
    assert "learn.env_steps" in markdown and "2000" in markdown
    assert "| goal_space.kind=vae | 3 | 0.8 | 0.75, 0.85 | 0.8 | range 0.7–0.9 (n=3) |" in markdown
    # the run directories, relative to the report: they hold no path of the machine
    runs = json.loads((out / "configurations.json").read_text())["goal_space.kind=vae"]["runs"]
    assert len(runs) == 3 and not any(Path(run).is_absolute() for run in runs)
    assert all((out / run / "config.yaml").is_file() for run in runs)


def test_bootstrap_is_deterministic_and_contains_the_mean():
    values = [0.1, 0.4, 0.35, 0.8, 0.55]
    low, high = bootstrap_mean_ci(values)
    assert (low, high) == bootstrap_mean_ci(values)
    assert low < np.mean(values) < high
    assert bootstrap_mean_ci([2.0]) == (2.0, 2.0)
    assert bootstrap_mean_ci([0.5] * 6) == (0.5, 0.5)  # BCa would have no interval here


def test_bootstrap_is_scipys_percentile_interval_with_a_fixed_seed():
    values = [0.1, 0.4, 0.35, 0.8, 0.55]
    assert bootstrap_mean_ci(values) == scipy_percentile_ci(values)
    assert bootstrap_mean_ci(values) == (pytest.approx(0.24), pytest.approx(0.65))
    assert bootstrap_mean_ci(values, seed=1) == scipy_percentile_ci(values, seed=1)
    # The seed is used (seven values: enough distinct resample means for it to show).
    seven = [0.13, 0.41, 0.37, 0.82, 0.56, 0.29, 0.71]
    assert bootstrap_mean_ci(seven, seed=1) == scipy_percentile_ci(seven, seed=1)
    assert bootstrap_mean_ci(seven, seed=1) != bootstrap_mean_ci(seven)
    bca = scipy.stats.bootstrap(
        (np.asarray(values),), np.mean, n_resamples=10_000, rng=np.random.default_rng(0)
    ).confidence_interval
    assert bootstrap_mean_ci(values) != (bca.low, bca.high)


def test_adjusted_p_values_are_scipys_false_discovery_control():
    def test(p_value):
        note = "" if p_value is not None else "n too small (< 3 runs a side)"
        return MannWhitney("success", "a", "b", 5, 5, None, p_value, note)

    raw = [0.04, None, 0.5, 0.9, 0.01]
    adjusted = adjust_p_values([test(p) for p in raw])
    assert [t.p_value for t in adjusted] == raw  # same order, raw p-values kept
    expected = scipy.stats.false_discovery_control([0.04, 0.5, 0.9, 0.01], method="bh")
    kept = [t.p_adjusted for t in adjusted if t.p_value is not None]
    np.testing.assert_allclose(kept, expected)
    # BH by hand: 0.04 * 4/2, 0.5 * 4/3, 0.9 * 4/4, 0.01 * 4/1.
    assert [t.p_adjusted for t in adjusted] == [
        pytest.approx(0.08),
        None,
        pytest.approx(2 / 3),
        pytest.approx(0.9),
        pytest.approx(0.04),
    ]
    assert [t.significant for t in adjusted] == [False, False, False, False, True]
    assert adjust_p_values([test(None)])[0].p_adjusted is None
    assert adjust_p_values([]) == ()


def test_report_adjusts_over_all_its_tests_and_calls_significant_by_adjusted_p(tmp_path):
    report = run_report([configurations(tmp_path / "runs", SUCCESS_5, SSE_5)], tmp_path / "out")
    pairs = [("ae", "vae"), ("ae", "vqvae"), ("vae", "vqvae")]
    raw = []
    for data in (SUCCESS_5, SSE_5):
        for a, b in pairs:
            raw.append(scipy.stats.mannwhitneyu(data[a], data[b], alternative="two-sided").pvalue)
    assert [t.p_value for t in report.tests] == pytest.approx(raw)
    # One family: the six tests of both metrics together, not three per metric.
    expected = scipy.stats.false_discovery_control(raw, method="bh")
    np.testing.assert_allclose([t.p_adjusted for t in report.tests], expected)
    ae_vae = report.tests[0]
    assert (ae_vae.metric, ae_vae.configuration_a, ae_vae.configuration_b) == (
        "success",
        "goal_space.kind=ae",
        "goal_space.kind=vae",
    )
    assert ae_vae.p_value == pytest.approx(2 / 63) and ae_vae.p_value < 0.05
    assert ae_vae.p_adjusted == pytest.approx(2 / 63 * 6 / 3)  # rank 3 of 6
    assert [t.significant for t in report.tests] == [False, True, True, False, False, False]

    out = tmp_path / "out"
    rows = list(csv.DictReader((out / "mann_whitney.csv").read_text().splitlines()))
    assert [float(r["p_adjusted"]) for r in rows] == pytest.approx(list(expected))
    assert [r["significant"] for r in rows] == ["False", "True", "True", "False", "False", "False"]
    data = json.loads((out / "mann_whitney.json").read_text())
    assert data["family_size"] == 6 and data["family"].startswith("all Mann-Whitney U tests")
    assert data["tests"][0]["p_adjusted"] == pytest.approx(2 / 63 * 2)
    assert data["tests"][0]["significant"] is False
    markdown = (out / "report.md").read_text()
    assert "Benjamini-Hochberg" in markdown and "6 tests here" in markdown
    assert (
        "| success | goal_space.kind=ae | goal_space.kind=vae | 5 | 5 | 2 | 0.03175 | 0.06349 "
        "| no |" in markdown
    )
    assert (
        "| success | goal_space.kind=ae | goal_space.kind=vqvae | 5 | 5 | 25 | 0.007937 | 0.02381 "
        "| yes |" in markdown
    )


def test_fewer_than_five_seeds_give_the_range_five_the_bootstrap_interval(tmp_path):
    success = {"ae": SUCCESS_5["ae"], "vae": SUCCESS_5["vae"][:4]}
    sse = {"ae": SSE_5["ae"], "vae": SSE_5["vae"][:4]}
    report = run_report([configurations(tmp_path / "runs", success, sse)], tmp_path / "out")
    five = stats(report, "goal_space.kind=ae", "success")
    assert five.n == 5 and five.has_ci
    assert (five.ci95_low, five.ci95_high) == scipy_percentile_ci(SUCCESS_5["ae"])
    assert (five.ci95_low, five.ci95_high) == (pytest.approx(0.64), pytest.approx(0.752))
    assert (five.minimum, five.maximum) == (0.6, 0.77)
    four = stats(report, "goal_space.kind=vae", "success")
    assert four.n == 4 and not four.has_ci and four.ci95_low is None
    assert (four.minimum, four.maximum) == (0.8, 0.95)

    out = tmp_path / "out"
    rows = {
        (r["configuration"], r["metric"]): r
        for r in csv.DictReader((out / "final_performance.csv").read_text().splitlines())
    }
    ae = rows[("goal_space.kind=ae", "success")]
    assert (float(ae["ci95_low"]), float(ae["ci95_high"])) == (
        pytest.approx(0.64),
        pytest.approx(0.752),
    )
    vae = rows[("goal_space.kind=vae", "success")]
    assert (vae["min"], vae["max"], vae["ci95_low"], vae["ci95_high"]) == ("0.8", "0.95", "", "")
    markdown = (out / "report.md").read_text()
    assert "95% CI of the mean (n ≥ 5) or range (n < 5)" in markdown
    assert "| goal_space.kind=ae | 5 | 0.7 | 0.65, 0.76 | 0.696 | CI [0.64, 0.752] |" in markdown
    assert (
        "| goal_space.kind=vae | 4 | 0.875 | 0.8375, 0.9125 | 0.875 | range 0.8–0.95 (n=4) |"
        in (markdown)
    )


def test_curves_median_band_and_mismatched_steps(tmp_path):
    root = tmp_path / "runs"
    write_run(root / "a", 0, success=(0.0, 0.4, 0.8), exploration=False)
    write_run(root / "b", 1, success=(0.2, 0.6, 1.0), exploration=False)
    write_run(root / "c", 2, steps=(0, 2000), success=(0.1, 0.3), exploration=False)
    write_run(root / "d", 3, steps=(0, 4000), success=(0.0, 1.0), exploration=False)
    report = run_report([root], tmp_path / "out", group_by=["goal_space.kind"])
    (configuration,) = report.configurations
    assert configuration.label == "goal_space.kind=vae"  # group_by labels even a single one
    curve = report.curves[(configuration.label, "success")]
    np.testing.assert_array_equal(curve.steps, [0, 1000, 2000, 4000])
    # At 1000: a 0.4, b 0.6, c interpolated 0.2, d interpolated 0.25; d alone at 4000.
    np.testing.assert_allclose(curve.median, [0.05, 0.325, 0.65, 1.0])
    np.testing.assert_allclose(curve.q25[1], np.percentile([0.4, 0.6, 0.2, 0.25], 25))
    np.testing.assert_array_equal(curve.n, [4, 4, 4, 1])
    # Without eval.json the final value is the last metrics row.
    assert stats(report, configuration.label, "success").median == pytest.approx(0.9)
    assert report.exploration == ()
    assert "Exploration" not in (tmp_path / "out/report.md").read_text()


def test_two_seed_groups_are_n_too_small(tmp_path):
    report = run_report([two_configurations(tmp_path / "runs", seeds=(0, 1))], tmp_path / "o")
    assert report.tests and all(t.u is None and t.p_value is None for t in report.tests)
    assert all(t.p_adjusted is None and not t.significant for t in report.tests)
    assert all(t.note.startswith("n too small") for t in report.tests)
    assert "n too small" in (tmp_path / "o/report.md").read_text()


def test_sweep_discovery_group_by_and_readable_labels(tmp_path):
    sweep = tmp_path / "multirun/2025-01-01"
    for i, (reward, space) in enumerate([("mse", "vae"), ("log", "vae"), ("mse", "vqvae")]):
        run = write_run(sweep / str(i), seed=i, goal_space=space, reward=reward)
        (run / ".hydra").mkdir()  # Hydra's own copy is not a run directory
        (run / ".hydra/config.yaml").write_text("seed: 99\n")
    single = write_run(tmp_path / "single", seed=7, goal_space="vqvae", reward="log")
    found = find_run_dirs([sweep.parent, single, sweep / "0"])
    assert len(found) == 4 and all(".hydra" not in str(p) for p in found)

    # Ablations of a baseline are named by what they change, the baseline in full.
    ablations = run_report([sweep], tmp_path / "ablations")
    assert [c.label for c in ablations.configurations] == [
        "goal_space.kind=vae, reward=mse",
        "goal_space.kind=vqvae",
        "reward=log",
    ]
    report = run_report([sweep.parent, single], tmp_path / "out")
    assert [c.label for c in report.configurations] == [  # a full grid: no default value
        "goal_space.kind=vae, reward=log",
        "goal_space.kind=vae, reward=mse",
        "goal_space.kind=vqvae, reward=log",
        "goal_space.kind=vqvae, reward=mse",
    ]
    by_reward = run_report([sweep.parent, single], tmp_path / "out2", group_by=["reward"])
    assert [(c.label, c.seeds) for c in by_reward.configurations] == [
        ("reward=log", [1, 7]),
        ("reward=mse", [0, 2]),
    ]
    with pytest.raises(ReportError, match="no_such.key"):
        run_report([single], tmp_path / "out3", group_by=["no_such.key"])


def test_cli_writes_the_report_and_skips_runs_without_metrics(tmp_path, capsys):
    root = two_configurations(tmp_path / "runs")
    stopped = root / "stopped"
    stopped.mkdir()
    OmegaConf.save(OmegaConf.create({"seed": 5}), stopped / "config.yaml")
    assert main(["report", str(root), "--group-by", "goal_space.kind"]) == 0
    captured = capsys.readouterr()
    assert f"skipping {stopped}" in captured.err
    assert "goal_space.kind=vqvae: 3 seeds" in captured.out
    markdown = (tmp_path / "report/report.md").read_text()  # default: beside the runs
    assert str(stopped) in markdown
    assert main_report([str(root), "--out", str(tmp_path / "elsewhere")]) == 0
    assert (tmp_path / "elsewhere/report.md").is_file()


@pytest.mark.parametrize(
    "case", ["no_runs", "missing_path", "garbage_metrics", "empty_metrics", "all_skipped"]
)
def test_bad_input_exits_2_naming_the_path(tmp_path, capsys, case):
    target = tmp_path / "runs"
    target.mkdir()
    if case == "missing_path":
        target = tmp_path / "nowhere"
    elif case != "no_runs":
        run = write_run(target / "bad", 0, exploration=False)
        named = run / "metrics.csv"
        if case == "garbage_metrics":
            named.write_text("garbage\nnot,numbers\n")
        elif case == "empty_metrics":
            named.write_text(",".join(HEADER) + "\n")
        else:
            named.unlink()
            named = run
    assert main_report([str(target), "--out", str(tmp_path / "out")]) == BAD_INPUT
    err = capsys.readouterr().err
    assert "agrl report: error:" in err
    assert str(named if case not in ("no_runs", "missing_path") else target) in err
    assert not (tmp_path / "out/report.md").exists()


def test_a_non_number_in_metrics_is_an_error(tmp_path):
    run = write_run(tmp_path / "run", 0, exploration=False)
    (run / "metrics.csv").write_text("env_steps,eval/success\n100,high\n")
    with pytest.raises(ReportError, match="'high', not a number"):
        run_report([run], tmp_path / "out")


def test_waypoint_success_is_reported_when_runs_have_it(tmp_path):
    root = two_configurations(tmp_path / "runs")
    assert {s.metric for s in run_report([root], tmp_path / "plain").final} == {
        "success",
        "final_distance_median",
        "sum_sq_error",
    }
    for i, seed in enumerate((0, 1, 2)):
        run = root / f"vae_{seed}"
        data = json.loads((run / "eval.json").read_text())
        data["waypoints"] = {"success": 0.9 + i / 100}
        (run / "eval.json").write_text(json.dumps(data))
    report = run_report([root], tmp_path / "out")
    assert stats(report, "goal_space.kind=vae", "waypoints_success").median == pytest.approx(0.91)
    assert stats(report, "goal_space.kind=vqvae", "waypoints_success").n == 0
    assert (
        "success following waypoints (`waypoints_success`)"
        in (tmp_path / "out" / "report.md").read_text()
    )


def test_waypoint_success_curves_come_from_metrics_csv(tmp_path):
    run = write_run(tmp_path / "runs" / "a", 0)
    rows = list(csv.reader((run / "metrics.csv").read_text().splitlines()))
    rows[0].append("eval_waypoints/success")
    for row, value in zip(rows[1:], ("0.1", "0.6", "0.95")):
        row.append(value)
    (run / "metrics.csv").write_text("\n".join(",".join(r) for r in rows) + "\n")
    report = run_report([tmp_path / "runs"], tmp_path / "out")
    curve = report.curves[("all runs", "waypoints_success")]
    assert list(curve.median) == [0.1, 0.6, 0.95]
    assert stats(report, "all runs", "waypoints_success").median == 0.95


def test_runs_of_different_budgets_compare_at_a_common_one(tmp_path, capsys):
    # seed 0 ran to 4000 steps, seeds 1 and 2 to 2000: all are read as they stood at 2000
    long = {"steps": (0, 1000, 2000, 3000, 4000), "success": (0.0, 0.2, 0.4, 0.6, 0.9)}
    long.update(sse=(9.0, 7.0, 5.0, 3.0, 1.0), distance=(90.0, 70.0, 50.0, 30.0, 10.0))
    long.update(seconds=(0.0, 60.0, 120.0, 180.0, 240.0))
    write_run(tmp_path / "runs" / "s0", 0, eval_json={"success": 0.9, "sum_sq_error": 1.0}, **long)
    for seed, success in ((1, 0.3), (2, 0.5)):
        final = {"success": success, "sum_sq_error": 5.0}
        write_run(
            tmp_path / "runs" / f"s{seed}",
            seed,
            success=(0.0, 0.1, success),
            eval_json=final,
            seconds=(0.0, 90.0, 180.0),
        )
    report = run_report([tmp_path / "runs"], tmp_path / "at", ["reward"], at_steps=2000)
    (configuration,) = report.configurations
    assert sorted(run.final["success"] for run in configuration.runs) == [0.3, 0.4, 0.5]
    assert all(run.env_steps == 2000 for run in configuration.runs)
    assert all(run.curves["success"][0].max() == 2000 for run in configuration.runs)
    assert sorted(run.seconds for run in configuration.runs) == [120.0, 180.0, 180.0]
    assert "| 2000 | 2.0–3.0 |" in (tmp_path / "at" / "report.md").read_text()  # training minutes
    whole = run_report([tmp_path / "runs"], tmp_path / "whole", ["reward"])
    assert sorted(run.final["success"] for run in whole.configurations[0].runs) == [0.3, 0.5, 0.9]
    assert "| 2000–4000 | 3.0–4.0 |" in (tmp_path / "whole" / "report.md").read_text()
    # from the command line; a budget no run has evaluated by is refused in one line
    out = tmp_path / "cli"
    assert main(["report", str(tmp_path / "runs"), "--out", str(out), "--at-steps", "2000"]) == 0
    assert "as it stood at 2000 env steps" in (out / "report.md").read_text()
    assert main(["report", str(tmp_path / "runs"), "--at-steps", "-1"]) == BAD_INPUT
    assert "no evaluation at or before -1 env steps" in capsys.readouterr().err
