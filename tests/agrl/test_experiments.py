"""The named experiments: `paper` and `original` (the paper's text and its authors' code) on
the mobile robot and the arm, chosen on the command line."""

import pytest

from agrl.artifacts import read_csv
from agrl.cli import main
from agrl.conf.schema import config_errors


@pytest.mark.parametrize(
    ("experiment", "expected"),
    [
        ("paper", {"reward": "mse", "learn.goals": "prior", "env.action": "dv"}),
        ("original", {"reward": "exp", "learn.goals": "posterior", "learn.sigma2_decay": 0.85}),
        ("paper_arm", {"env.name": "arm", "reward": "mse", "goal_space.model.latent_dim": 1}),
        ("original_arm", {"env.name": "arm", "reward": "distance", "learn.goals": "posterior"}),
    ],
)
def test_each_experiment_composes_to_its_settings(compose_config, experiment, expected):
    from omegaconf import OmegaConf

    cfg = compose_config(f"experiment={experiment}")
    assert config_errors(cfg) == []
    for key, value in expected.items():
        assert OmegaConf.select(cfg, key) == value, key
    # Every experiment is the paper's plain TD3 from the fixed start, at the authors' budget.
    assert (cfg.learn.her, cfg.learn.start, cfg.learn.loss_function) == (False, "fixed", "l2")
    assert cfg.learn.env_steps == (4_800_000 if cfg.env.name == "diffdrive" else 1_600_000)
    assert cfg.env.robot_frame_goal is False and "distill" not in cfg.run_stages


def test_the_command_line_wins_over_an_experiment(compose_config):
    cfg = compose_config("experiment=original", "learn.env_steps=1000", "reward_sigma2=50")
    assert (cfg.learn.env_steps, cfg.reward_sigma2, cfg.learn.goals) == (1000, 50, "posterior")


def test_the_original_experiment_runs_end_to_end(tmp_path, tiny):
    run_dir = tmp_path / "original"
    budget = ["learn.sigma2_decay_episodes=16", "learn.buffer_size=2000", "learn.warmup_frames=640"]
    assert main(["run", "experiment=original", f"run_dir={run_dir}", *tiny, *budget]) == 0
    rows = read_csv(run_dir / "metrics.csv")
    # 16 robots a batch: sigma2 100 for the first batch's episodes, then x 0.85 per batch.
    assert [round(float(r["train/reward_sigma2"]), 2) for r in rows] == [100.0, 85.0]
    assert float(rows[-1]["train/goal_valid"]) > 0.5  # posterior goals near explored states
