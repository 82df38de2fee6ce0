"""The named experiments, chosen on the command line and never by a file's name: `paper` and
`original` (the paper's text and its authors' code) on the mobile robot and the arm, and the
settings tuned here (`dots_distill`, `maze`, `alley`, `arm`...). What each composes to is
pinned in test_composed_configs.py."""

import json

import pytest
import yaml
from omegaconf import OmegaConf

from agrl.artifacts import read_csv
from agrl.cli import CONF_DIR, CONFIG_ERROR, main
from agrl.conf.schema import config_errors
from agrl.modules import load_goal_model


@pytest.mark.parametrize(
    ("experiment", "expected"),
    [
        ("paper", {"reward": "mse", "learn.goals": "prior", "env.action": "dv"}),
        (
            "original",
            {"reward": "exp", "learn.goals": "posterior", "learn.sigma2_decay.factor": 0.85},
        ),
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
    assert (cfg.learn.her, cfg.learn.start, cfg.learn.loss_function) == (None, "fixed", "l2")
    assert cfg.learn.env_steps == (4_800_000 if cfg.env.name == "diffdrive" else 1_600_000)
    assert cfg.env.robot_frame_goal is False and "distill" not in cfg.run_stages


EXPERIMENTS = sorted(p.stem for p in (CONF_DIR / "experiment").glob("*.yaml"))


@pytest.mark.parametrize("experiment", EXPERIMENTS)
def test_every_experiment_fits_the_schema(compose_config, experiment):
    assert config_errors(compose_config(f"experiment={experiment}")) == []


def test_no_config_is_chosen_by_a_name_built_from_other_choices():
    for path in CONF_DIR.rglob("*.yaml"):
        defaults = yaml.safe_load(path.read_text()).get("defaults", [])
        assert "${" not in str(defaults), path


def test_without_an_experiment_agrl_run_is_the_plain_td3_settings(compose_config):
    for overrides in ([], ["env=arm_capsule"], ["env=diffdrive_maze"]):
        cfg = compose_config(*overrides)
        assert cfg.learn.her is None and cfg.learn.loss_function == "l2", overrides
        assert list(cfg.run_stages) == ["explore", "discover", "learn"]
    assert compose_config().goal_space.model.latent_dim == 2  # vae.yaml's, not the maze's 1
    assert compose_config("env=diffdrive_maze").goal_space.model.latent_dim == 2


def test_experiments_combine_in_a_list(compose_config):
    cfg = compose_config("experiment=[maze,paper]")  # the paper's method with the maze's VAE
    assert (cfg.env.map, cfg.goal_space.model.latent_dim, cfg.learn.goals) == ("maze", 1, "prior")
    assert config_errors(cfg) == []


def test_an_experiment_for_another_goal_space_is_refused(tmp_path, capsys):
    args = ["run", f"run_dir={tmp_path}", "experiment=arm", "goal_space=vqvae"]
    assert main(args) == CONFIG_ERROR  # the arm's VAE settings do not fit a VQ-VAE
    assert "goal_space.model.latent_dim: unknown key" in capsys.readouterr().err


def test_the_direct_learning_runs_on_the_vqvae_goal_space(tmp_path, tiny):
    run_dir = tmp_path / "direct_vqvae"
    tiny = [o for o in tiny if not o.startswith("experiment=")]
    final = ["learn.selection.final_actor_steps={steps:20,validate_every:10}"]
    assert main(["run", "experiment=direct_vqvae", f"run_dir={run_dir}", *tiny, *final]) == 0
    model = load_goal_model(run_dir / "goal_model.pt")
    assert model.code_dim == 10  # the policy sees the VQ-VAE's one-hot code
    selected = json.loads((run_dir / "eval.json").read_text())["selected"]
    assert selected["final_actor_steps"] in (0, 10, 20)  # the final steps validated too
    select = (run_dir / "logs" / "scalars" / "select" / "success.csv").read_text().splitlines()
    assert len(select) == 1 + 2  # at the end of the budget, then after 10 and 20 actor steps


@pytest.mark.parametrize("experiment", [e for e in EXPERIMENTS if e != "smoke"])
def test_smoke_after_an_experiment_cuts_every_budget_of_it(compose_config, experiment):
    cfg = compose_config(f"experiment=[{experiment},smoke]")
    smoke = OmegaConf.load(CONF_DIR / "experiment" / "smoke.yaml")
    budgets = ["explore.env_steps", "goal_space.train.epochs", "learn.env_steps"]
    budgets += ["learn.selection.every", "learn.selection.final_actor_steps.steps"]
    budgets += ["distill.iterations", "distill.steps_per_iteration"]
    for key in budgets:
        assert OmegaConf.select(cfg, key) == OmegaConf.select(smoke, key), key


def test_the_command_line_wins_over_an_experiment(compose_config):
    cfg = compose_config("experiment=original", "learn.env_steps=1000", "reward_sigma2=50")
    assert (cfg.learn.env_steps, cfg.reward_sigma2, cfg.learn.goals) == (1000, 50, "posterior")


def test_the_original_experiment_runs_end_to_end(tmp_path, tiny):
    run_dir = tmp_path / "original"
    budget = ["learn.sigma2_decay.episodes=16", "learn.buffer_size=2000", "learn.warmup_frames=640"]
    tiny = [o for o in tiny if not o.startswith("experiment=")]
    assert main(["run", "experiment=original", f"run_dir={run_dir}", *tiny, *budget]) == 0
    rows = read_csv(run_dir / "metrics.csv")
    # 16 robots a batch: sigma2 100 for the first batch's episodes, then x 0.85 per batch.
    assert [round(float(r["train/reward_sigma2"]), 2) for r in rows] == [100.0, 85.0]
    assert float(rows[-1]["train/goal_valid"]) > 0.5  # posterior goals near explored states


def test_the_mobile_maps_default_to_the_papers_dv_robot(compose_config):
    for env in ("diffdrive_dots", "diffdrive_maze", "diffdrive_alley"):
        assert compose_config(f"env={env}").env.action == "dv"
    # the recipes tuned and measured with raw wheel commands keep them
    for experiment in ("dots_distill", "maze", "alley"):
        assert compose_config(f"experiment={experiment}").env.action == "wheels"
    assert compose_config("experiment=[maze,paper]").env.action == "dv"
