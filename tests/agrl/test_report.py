"""Tests of ``agrl report`` on fake run directories holding the contract files."""

import csv
import json

import numpy as np
import pytest
import scipy.stats
from omegaconf import OmegaConf

from agrl.report import (
    BAD_INPUT,
    ReportError,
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
    assert success.ci95_low <= success.mean <= success.ci95_high
    assert 0.7 - 1e-9 <= success.ci95_low < success.ci95_high <= 0.9 + 1e-9  # within the data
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
    markdown = (out / "report.md").read_text()
    assert all(label in markdown for label in labels)
    assert "![learning curves](learning_curves.png)" in markdown
    assert "| goal_space.kind=vqvae | 3 | 0, 1, 2 |" in markdown  # the seed count
    assert "n too small" not in markdown
    assert "figures/goal_space.kind_vqvae_exploration.png" in markdown
    assert "learn.env_steps" in markdown and "2000" in markdown


def test_bootstrap_is_deterministic_and_contains_the_mean():
    values = [0.1, 0.4, 0.35, 0.8, 0.55]
    low, high = bootstrap_mean_ci(values)
    assert (low, high) == bootstrap_mean_ci(values)
    assert low < np.mean(values) < high
    assert bootstrap_mean_ci([2.0]) == (2.0, 2.0)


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
    assert main_report([str(root), "--group-by", "goal_space.kind"]) == 0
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
