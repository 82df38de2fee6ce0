"""The multirun launchers on their real engines, run as a user runs them: one recipe (two
configurations, one seed, budgets of seconds) through ``agrl recipe`` with joblib, with
submitit's local executor (the code path of Slurm, without the scheduler) and with a Ray head
started here; then ``agrl report`` on each. The pipeline is deterministic on CPU, so every
launcher gives the same numbers. Also: each launcher's config composes from agrl's files and
from the recipes', as the plugin's launcher with agrl's defaults, checked by the plugin's
schema, without a Hydra warning.

Marked ``launchers``: ``make test-launchers`` installs the extras (``agrl[slurm,ray]``) and runs
it (85 s on 2 cores beside one other training, 3 to 4 min under heavy load); the default
suite leaves it out.
"""

import json
import os
import subprocess
import sys
import warnings
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir, initialize_config_module
from omegaconf import OmegaConf

from agrl.cli import CONFIG_ERROR, RECIPES_DIR, main
from agrl.launchers import end_session, local_ray_head

pytestmark = pytest.mark.launchers

AGRL = str(Path(sys.executable).with_name("agrl"))
RECIPE = "mobile_continuous_vs_discrete"  # two configurations: AGRL and AGRL-discrete
# Seconds per job: a small archive, a few epochs, one evaluation of 640 learning steps.
TINY = [
    "seed=0",
    "experiment=smoke",  # budgets of seconds (agrl/conf/experiment/smoke.yaml)
]
# Every job's process: no progress bars; BLAS on one thread, as threads=1 puts torch (on a
# loaded 2-core machine, scipy's OpenBLAS threads make discover's mixture fit ~6x slower).
JOB_ENV = {"TQDM_DISABLE": "1", "OPENBLAS_NUM_THREADS": "1", "MUJOCO_GL": "egl"}
REPORT_FILES = ("final_performance.csv", "exploration.csv", "mann_whitney.csv")


def _agrl(args: list[str], cwd: Path, env: dict[str, str], timeout_s: float = 300) -> None:
    """Runs the agrl command in ``cwd`` in a session of its own, which is ended after it
    (with every job process it left, also when it fails or hangs)."""
    cwd.mkdir(parents=True, exist_ok=True)
    log = cwd / "agrl.log"
    with open(log, "w") as out:
        command = subprocess.Popen(
            [AGRL, *args], cwd=cwd, env=env, stdout=out, stderr=subprocess.STDOUT,
            start_new_session=True,
        )  # fmt: skip
        try:
            code = command.wait(timeout=timeout_s)
        finally:
            end_session(command)
    assert code == 0, log.read_text()[-4000:]


def _numbers(sweep: Path) -> dict[str, dict]:
    """Each job's evaluation and stage results (durations left out) and stage keys (the
    hash of its config, inputs and code), by job directory."""
    jobs = {}
    for evaluation in sorted(sweep.rglob("eval.json")):
        job = evaluation.parent
        stages = {}
        for path in sorted((job / "stages").glob("*.json")):
            record = json.loads(path.read_text())
            assert record["finished"], path
            result = {k: v for k, v in record["result"].items() if k != "seconds"}
            stages[path.stem] = {"key": record["key"], "result": result}
        jobs[str(job.relative_to(sweep))] = {
            "eval": json.loads(evaluation.read_text()),
            "stages": stages,
        }
    return jobs


def _report(sweep: Path, out: Path) -> dict[str, object]:
    """``agrl report`` on ``sweep``: its tables, and its configurations without their run
    directories."""
    assert main(["report", str(sweep), "--out", str(out)]) == 0
    configurations = json.loads((out / "configurations.json").read_text())
    for configuration in configurations.values():
        del configuration["runs"]
    return {
        "configurations": configurations,
        **{name: (out / name).read_text() for name in REPORT_FILES},
    }


@pytest.mark.parametrize(
    ("launcher", "target", "defaults"),
    [
        ("submitit_slurm", "SlurmLauncher", {"timeout_min": 360, "cpus_per_task": 2}),
        ("submitit_local", "LocalLauncher", {"timeout_min": 360}),
        ("ray", "RayLauncher", {"ray": {"init": {"address": None, "object_store_memory": None},
                                        "remote": {"num_cpus": 2, "num_gpus": 0}}}),
        ("joblib", "JoblibLauncher", {"n_jobs": 2}),
    ],
)  # fmt: skip
@pytest.mark.parametrize("where", ["agrl/conf", "recipes"])
def test_a_launcher_is_the_plugins_with_agrls_defaults(launcher, target, defaults, where):
    overrides = [f"hydra/launcher={launcher}"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # Hydra's automatic schema matching would warn
        if where == "recipes":  # as agrl recipe composes: the recipe's dir, then agrl's
            with initialize_config_dir(str(RECIPES_DIR), version_base=None):
                searchpath = "hydra.searchpath=[pkg://agrl.conf]"
                cfg = compose(RECIPE, [searchpath, *overrides], return_hydra_config=True)
        else:
            with initialize_config_module("agrl.conf", version_base=None):
                cfg = compose("config", overrides, return_hydra_config=True)
    node = cfg.hydra.launcher
    assert node._target_.endswith(f"_launcher.{target}")
    assert OmegaConf.get_type(node).__module__.startswith("hydra_plugins.")  # its schema
    plain = OmegaConf.to_container(node)
    assert {key: plain[key] for key in defaults} == defaults


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("hydra.launcher.timeout_min=soon", "hydra.launcher.timeout_min='soon': expected an"),
        ("hydra.launcher.partiton=gpu", "hydra.launcher.partiton"),
    ],
)
def test_the_plugins_schema_checks_a_launcher_setting(capsys, override, message):
    args = ["recipe", RECIPE, "hydra/launcher=submitit_slurm", override]
    assert main(args) == CONFIG_ERROR
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1


def test_a_recipe_gives_the_same_numbers_through_every_launcher(tmp_path, monkeypatch):
    env = {**os.environ, **JOB_ENV}  # with this test's private stage cache (conftest.py)
    args = ["recipe", RECIPE, *TINY]
    _agrl([*args, "hydra/launcher=joblib"], tmp_path / "joblib", env)
    # resume=true from the start, as on Slurm with requeues: on new job directories it runs
    # every stage, to the same numbers
    local = [*args, "hydra/launcher=submitit_local", "resume=true"]
    _agrl(local, tmp_path / "submitit_local", env)
    # The head starts in a directory of its own, as on a cluster: its workers start there, and
    # the jobs still write under the directory of the command.
    node = tmp_path / "ray_node"
    node.mkdir()
    with local_ray_head(num_cpus=2, cwd=node, env=env) as (address, ray_env):
        ray = [
            *args,
            "hydra/launcher=ray",
            f"hydra.launcher.ray.init.address={address}",
            "hydra.launcher.ray.remote.num_cpus=1",  # both jobs at once on the 2 CPUs
        ]
        _agrl(ray, tmp_path / "ray", {**env, **ray_env})
    assert not (node / "multirun").exists()

    launchers = ("joblib", "submitit_local", "ray")
    sweeps = {name: tmp_path / name / "multirun" / RECIPE for name in launchers}
    numbers = {name: _numbers(sweep) for name, sweep in sweeps.items()}
    assert sorted(numbers["joblib"]) == ["AGRL-discrete/seed0", "AGRL/seed0"]
    assert numbers["submitit_local"] == numbers["joblib"]
    assert numbers["ray"] == numbers["joblib"]
    reports = {name: _report(sweep, tmp_path / f"report_{name}") for name, sweep in sweeps.items()}
    assert reports["submitit_local"] == reports["joblib"]
    assert reports["ray"] == reports["joblib"]
    assert list(reports["joblib"]["configurations"]) == ["label=AGRL", "label=AGRL-discrete"]
    assert list((sweeps["submitit_local"] / ".submitit").iterdir())  # submitit's job files

    # A preempted or killed job: the same command with resume=true, from the same directory,
    # reruns the sweep in the same job directories and skips every finished stage.
    records = sorted(sweeps["joblib"].rglob("stages/*.json"))
    before = [path.read_bytes() for path in records]
    monkeypatch.chdir(tmp_path / "joblib")
    assert main([*args, "hydra/launcher=joblib", "resume=true"]) == 0
    assert [path.read_bytes() for path in records] == before
