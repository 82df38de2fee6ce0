"""The recipes (every job of every one composes as pinned: test_composed_configs.py), and one
run end to end through the joblib launcher (the others: test_launchers.py)."""

import os
import sys
import warnings
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from agrl.cli import CONFIG_ERROR, RECIPES_DIR, main
from agrl.conf.schema import with_lever_defaults
from agrl.launchers import EXTRAS

RECIPES = sorted(p.stem for p in RECIPES_DIR.glob("*.yaml"))


def test_the_paper_recipes_are_there():
    assert {"manipulator", "mobile_continuous_vs_discrete", "rewards", "maze", "alley"} <= set(
        RECIPES
    )


@pytest.mark.parametrize("recipe", ["rewards", "mobile_continuous_vs_discrete", "waypoints"])
def test_the_dots_recipes_keep_the_settings_they_were_measured_with(recipe):
    agrl_conf = ["hydra.searchpath=[pkg://agrl.conf]"]
    with initialize_config_dir(str(RECIPES_DIR), version_base=None):
        for reward in ("mse", "log", "exp") if recipe == "rewards" else (None,):
            overrides = [*agrl_conf, *([f"reward={reward}"] if reward else [])]
            cfg = with_lever_defaults(compose(recipe, overrides))
            # no experiment: not experiment=dots_distill's settings
            assert cfg.env.robot_frame_scale == 100.0 and (
                cfg.learn.her is None or cfg.learn.her.ratio == 0.8
            )
            assert list(cfg.run_stages) == ["explore", "discover", "learn"]
            assert cfg.reward == (reward or ("exp" if recipe == "waypoints" else "mse"))


@pytest.mark.parametrize("recipe", RECIPES)
def test_a_recipe_launches_through_agrls_joblib_config(recipe):
    with initialize_config_dir(str(RECIPES_DIR), version_base=None), warnings.catch_warnings():
        warnings.simplefilter("error")  # Hydra's automatic schema matching would warn
        cfg = compose(recipe, ["hydra.searchpath=[pkg://agrl.conf]"], return_hydra_config=True)
    assert OmegaConf.get_type(cfg.hydra.launcher).__name__ == "JobLibLauncherConf"
    assert cfg.hydra.launcher.n_jobs == 2
    # under the command's directory, wherever a job runs
    assert cfg.hydra.sweep.dir == os.path.join(os.getcwd(), "multirun", recipe)


@pytest.mark.parametrize(
    ("command", "launcher", "needs"),
    [
        (["recipe", "rewards"], "ray", "the Ray launcher: pip install 'agrl[ray]'"),
        (["recipe", "maze"], "submitit_slurm", "the Submitit launcher: pip install 'agrl[slurm]'"),
        (["run", "-m"], "submitit_local", "the Submitit launcher: pip install 'agrl[slurm]'"),
    ],
)
def test_a_launcher_without_its_extra_is_one_line_naming_the_extra(
    tmp_path, monkeypatch, capsys, command, launcher, needs
):
    monkeypatch.setitem(sys.modules, EXTRAS[launcher].plugin, None)  # as if not installed
    monkeypatch.chdir(tmp_path)
    assert main([*command, f"hydra/launcher={launcher}"]) == CONFIG_ERROR
    error = f"agrl {command[0]}: hydra/launcher={launcher} needs {needs}\n"
    assert capsys.readouterr().err == error
    assert not list(tmp_path.iterdir())  # refused before Hydra ran


def test_a_recipe_runs_its_configurations_in_parallel_and_reports(tmp_path: Path, tiny):
    sweep_dir = tmp_path / "sweep"
    args = ["recipe", "mobile_continuous_vs_discrete", f"hydra.sweep.dir={sweep_dir}"]
    assert main([*args, *tiny, "seed=0"]) == 0
    runs = sorted(p.parent.relative_to(sweep_dir) for p in sweep_dir.rglob("eval.json"))
    assert runs == [Path("AGRL/seed0"), Path("AGRL-discrete/seed0")]
    out = tmp_path / "report"
    assert main(["report", str(sweep_dir), "--out", str(out)]) == 0
    report = (out / "report.md").read_text()
    assert "AGRL-discrete" in report and "label=AGRL" in report
    assert (out / "learning_curves.png").stat().st_size > 10_000


def test_an_unknown_recipe_is_a_clear_error(capsys):
    assert main(["recipe", "fig99"]) == CONFIG_ERROR
    assert "expected one of" in capsys.readouterr().err
    assert main(["recipe", "--help"]) == 0
    assert "manipulator" in capsys.readouterr().out
