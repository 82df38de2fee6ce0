import json

import pytest
import torch
from tensordict import TensorDict

from agrl.cli import CONFIG_ERROR, main
from agrl.modules import load_goal_model

TINY = [
    "explore.env_steps=12800",
    "explore.num_envs=32",
    "goal_space.train.epochs=20",
    "env.max_steps=50",
    "explore.explore_steps=50",
    "learn.env_steps=1600",
    "learn.num_envs=16",
    "learn.warmup_frames=800",
    "learn.eval_targets=16",
    "learn.batch_size=64",
    "distill.iterations=1",  # make run's experiment (direct_distill) ends with distill
    "distill.num_envs=16",
    "distill.steps_per_iteration=5",
]


def test_explore_and_discover_write_their_artifacts(tmp_path):
    run_dir = tmp_path / "run"
    assert main(["run", f"run_dir={run_dir}", *TINY, "experiment=direct_distill"]) == 0
    archive = TensorDict.load_memmap(run_dir / "archive")
    assert archive["achieved_goal"].shape[-1] == 2 and len(archive) > 100
    coverage = (run_dir / "coverage.csv").read_text().splitlines()
    assert coverage[0] == "env_steps,cells,coverage" and len(coverage) > 3
    model = load_goal_model(run_dir / "goal_model.pt")
    mean, log_var = model.decode(model.sample_prior(5, torch.Generator().manual_seed(0)))
    assert mean.shape == (5, 2) and log_var.shape == (5, 2)
    metrics = json.loads((run_dir / "discover.json").read_text())
    assert 0.0 <= metrics["feasibility"] <= 1.0
    evaluation = json.loads((run_dir / "eval.json").read_text())
    assert evaluation["n_targets"] == 16 and evaluation["env_steps"] == 1600
    for figure in ("exploration.png", "goal_space.png", "learning_curve.png", "trajectories.png"):
        assert (run_dir / figure).stat().st_size > 10_000
    assert "seed: 0" in (run_dir / "config.yaml").read_text()
    # make run's experiment also distils its waypoint agent into a student
    assert json.loads((run_dir / "distill.json").read_text())["student"]["n_targets"] == 16
    assert json.loads((run_dir / "stages" / "distill.json").read_text())["finished"]


@pytest.mark.parametrize(
    "overrides", [[], ["experiment=dots_distill", "run_stages=[explore,discover,learn]"]]
)
def test_run_stops_after_learning_unless_run_stages_says_otherwise(tmp_path, overrides):
    run_dir = tmp_path / "run"
    assert main(["run", f"run_dir={run_dir}", *TINY, *overrides]) == 0
    assert (run_dir / "actor.pt").is_file() and not (run_dir / "distill.json").exists()
    small = ["distill.iterations=1", "distill.num_envs=8", "distill.steps_per_iteration=5"]
    assert main(["distill", f"run_dir={run_dir}", *TINY, *overrides, *small]) == 0
    assert json.loads((run_dir / "distill.json").read_text())["student"]["n_targets"] == 16


@pytest.mark.parametrize(
    ("stages", "message"),
    [
        ("[explore,plan]", "run_stages: unknown stage 'plan': expected among explore, discover"),
        ("[explore,learn,discover]", "run_stages: 'learn' reads from 'discover', which comes"),
    ],
)
def test_bad_run_stages_are_refused_before_any_stage_runs(tmp_path, capsys, stages, message):
    run_dir = tmp_path / "run"
    assert main(["run", f"run_dir={run_dir}", f"run_stages={stages}"]) == CONFIG_ERROR
    assert message in capsys.readouterr().err
    assert not (run_dir / "stages").exists()


def test_uniform_baseline_on_the_arm(tmp_path):
    run_dir = tmp_path / "arm"
    args = ["explore", f"run_dir={run_dir}", "env=arm_capsule", "explore=uniform"]
    assert main([*args, "explore.num_states=500"]) == 0
    archive = TensorDict.load_memmap(run_dir / "archive")
    assert archive["achieved_goal"].shape == (500, 7)


def test_the_whole_pipeline_on_the_arm(tmp_path):
    run_dir = tmp_path / "arm_run"
    arm = ["env=arm_capsule", "experiment=arm", "env.max_steps=20", "explore.explore_steps=20"]
    assert main(["run", f"run_dir={run_dir}", *TINY, *arm]) == 0
    evaluation = json.loads((run_dir / "eval.json").read_text())
    assert evaluation["n_targets"] == 16 and 0.0 <= evaluation["success"] <= 1.0


def test_the_arm_experiments_set_its_learning_settings_unless_overridden(compose_config):
    for experiment, goal_space in (("arm", "vae"), ("arm_vqvae", "vqvae"), ("arm_joint", "joint")):
        cfg = compose_config(f"experiment={experiment}")
        assert (cfg.env.name, cfg.goal_space.kind) == ("arm", goal_space)
        assert (cfg.reward, cfg.reward_sigma2, cfg.learn.her.ratio) == ("exp", 0.2, 0.8)
        assert cfg.env.robot_frame_goal and cfg.env.robot_frame_scale == 0.5
        assert list(cfg.run_stages) == ["explore", "discover", "learn"]
    vae = compose_config("experiment=arm").goal_space.model
    assert (vae.latent_dim, vae.normalize) == (7, True)
    assert compose_config("experiment=arm", "reward=mse").reward == "mse"


def test_a_levers_key_on_the_command_line_turns_it_on_or_sets_it(compose_config):
    her = compose_config("learn.her.ratio=0.5").learn.her  # off by default: on with its defaults
    assert (her.ratio, her.strategy) == (0.5, "future")
    arm = compose_config("experiment=arm", "learn.her.strategy=final").learn.her
    assert (arm.ratio, arm.strategy) == (0.8, "final")  # arm_her.yaml's her: {} takes the key
    assert compose_config("experiment=arm", "learn.her=null").learn.her is None
    selection = compose_config("experiment=direct", "learn.selection.final_actor_steps={steps:20}")
    assert dict(selection.learn.selection.final_actor_steps) == {"steps": 20, "validate_every": 250}


def test_make_runs_experiment_sets_its_recipe_and_plain_td3_is_the_default(compose_config):
    recipe = compose_config("experiment=dots_distill")
    assert recipe.reward == "mse" and recipe.goal_space.model.latent_dim == 2
    learn = recipe.learn
    assert (learn.her.ratio, learn.loss_function, learn.env_steps) == (1.0, "l1", 400_000)
    assert recipe.env.robot_frame_scale == 25 and recipe.env.waypoints.spacing == 20
    assert list(recipe.run_stages) == ["explore", "discover", "learn", "distill"]
    overridden = compose_config("experiment=dots_distill", "learn.her.ratio=0.5")
    assert overridden.learn.her.ratio == 0.5  # the command line wins
    for overrides in ([], ["reward=exp"], ["reward=log"], ["goal_space=vqvae"]):
        paper = compose_config(*overrides)  # agrl/conf/learn/td3.yaml's TD3 settings
        assert paper.learn.her is None and paper.learn.loss_function == "l2"
        assert paper.env.robot_frame_scale == 100.0
        assert list(paper.run_stages) == ["explore", "discover", "learn"]


@pytest.mark.slow
def test_the_arm_goal_space_expresses_the_held_out_targets(tmp_path):
    from agrl.envs import BatchedArmEnv

    run_dir = tmp_path / "arm"
    for stage in ("explore", "discover"):
        assert main([stage, f"run_dir={run_dir}", "env=arm_capsule"]) == 0
    model = load_goal_model(run_dir / "goal_model.pt")
    targets = BatchedArmEnv().sample_valid_goals(200, torch.Generator().manual_seed(20240101))
    with torch.no_grad():
        error = (model.decode(model.encode(targets))[0] - targets).norm(dim=-1)
    assert (error <= 0.1).float().mean() >= 0.9  # the original's 1-D latent: 1 %


@pytest.mark.parametrize("space", ["vqvae", "joint"])
def test_discover_other_goal_spaces(tmp_path, space):
    run_dir = tmp_path / space
    epochs = ["goal_space.train.epochs=0"] if space == "joint" else []
    assert main(["run", f"run_dir={run_dir}", *TINY, f"goal_space={space}", *epochs]) == 0
    assert load_goal_model(run_dir / "goal_model.pt").kind == space
