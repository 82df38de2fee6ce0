import doctest
import json
import re
import shutil

import pytest
import torch
from PIL import Image
from torchrl.envs.utils import step_mdp

from agrl import load_policy, policy
from agrl.cli import CONFIG_ERROR, main
from agrl.evaluate import Evaluator
from agrl.modules._checksum import sha256_file

METRICS = ("success", "final_distance_mean", "final_distance_median", "sum_sq_error", "n_targets")


@pytest.fixture(scope="module")
def trained_run(discovered_dots, tiny, tmp_path_factory):
    """A whole tiny `agrl run` on `dots`: the learned actor and the distilled student."""
    run_dir = tmp_path_factory.mktemp("trained") / "run"
    shutil.copytree(discovered_dots, run_dir)
    stages = "run_stages=[explore,discover,learn,distill]"
    once = ["learn.eval_every=1280", "learn.checkpoint_every=1280"]  # at the end only
    assert main(["run", f"run_dir={run_dir}", *tiny, stages, *once, "cache=false"]) == 0
    assert (run_dir / "student.pt").is_file()
    return run_dir


def _closed_loop(agent, targets):
    """Episodes of the base env from its start, each action from ``agent.act`` on plain
    tensors: the actions and the achieved goals."""
    env = agent.make_env(len(targets)).base_env
    td = env.reset()
    actions, achieved = [], []
    for _ in range(env.max_steps):
        action = agent.act(td["observation"], targets, pose=td[agent.pose_key])
        td = step_mdp(env.step(td.set("action", action)))
        actions.append(action)
        achieved.append(td["achieved_goal"])
    return torch.stack(actions, 1), torch.stack(achieved, 1)


def test_the_docstring_example_runs(trained_run):
    examples = doctest.DocTestFinder().find(policy, globs={"run_dir": trained_run})
    runner = doctest.DocTestRunner()
    for example in examples:
        runner.run(example)
    assert runner.tries > 0 and runner.failures == 0


@pytest.mark.parametrize("which", ["actor", "student"])
def test_act_on_plain_tensors_gives_the_evaluations_actions(trained_run, which):
    agent = load_policy(trained_run, which)
    assert agent.kind == which and agent.pose_key == "state"
    evaluator = Evaluator(agent.cfg, agent.goal_model, waypoints=False)
    result, rollout = evaluator(agent, env_steps=0)  # the TensorDict path: env.rollout
    actions, achieved = _closed_loop(agent, evaluator.targets)
    assert torch.equal(actions, rollout["action"])
    assert torch.equal(achieved, rollout["next", "achieved_goal"])
    recorded = json.loads((trained_run / "eval.json").read_text())
    if which == "student":
        recorded = json.loads((trained_run / "distill.json").read_text())["student"]
    assert {k: getattr(result, k) for k in METRICS} == {k: recorded[k] for k in METRICS}
    with pytest.raises(ValueError, match="pass pose="):
        agent.act(rollout["observation"][:, 0, :4], evaluator.targets)


def test_auto_is_the_student_when_there_is_one(trained_run, tmp_path):
    assert load_policy(trained_run).kind == "student"
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    for name in ("config.yaml", "goal_model.pt", "actor.pt"):
        shutil.copy(trained_run / name, run_dir / name)
    assert load_policy(run_dir).kind == "actor"


def _no_gif(monkeypatch):
    """Skips the animation (seconds) where a test does not look at it."""
    monkeypatch.setattr(policy, "save_trajectories_gif", lambda *args, **kwargs: None)


def test_agrl_evaluate_reproduces_the_runs_evaluation_and_keeps_its_files(
    trained_run, capsys, monkeypatch
):
    before = {name: sha256_file(trained_run / name) for name in ("eval.json", "distill.json")}
    for which, recorded in (("actor", "eval.json"), ("auto", "distill.json")):
        out_dir = (
            trained_run / "evaluation" / f"held_out-{'actor' if which == 'actor' else 'student'}"
        )
        with monkeypatch.context() as patch:
            if which == "actor":
                _no_gif(patch)
            assert main(["evaluate", f"run_dir={trained_run}", f"policy={which}"]) == 0
        assert str(out_dir) in capsys.readouterr().out
        summary = json.loads((out_dir / "eval.json").read_text())
        expected = json.loads((trained_run / recorded).read_text())
        expected = expected["student"] if which == "auto" else expected
        assert {k: summary[k] for k in (*METRICS, "env_steps")} == {
            k: expected[k] for k in (*METRICS, "env_steps")
        }
        final = torch.tensor(summary["final_distances"])
        assert len(final) == 16 and float(final.median()) == summary["final_distance_median"]
    assert summary["policy"] == "student"
    assert (trained_run / "evaluation" / "held_out-actor" / "eval.json").is_file()  # both kept
    assert before == {name: sha256_file(trained_run / name) for name in before}
    assert (out_dir / "trajectories.png").stat().st_size > 10_000
    with Image.open(out_dir / "episodes.gif") as gif:
        assert gif.is_animated  # Pillow merges identical frames: robots at rest add none
    assert (out_dir / "episodes.gif").stat().st_size < 1_000_000


def test_agrl_evaluate_on_the_targets_of_a_csv(trained_run, tmp_path, monkeypatch):
    _no_gif(monkeypatch)
    targets = torch.tensor([[450.0, 120.0], [300.0, 300.0], [520.0, 480.0]])
    csv = tmp_path / "my targets.csv"
    csv.write_text("x,y\n" + "".join(f"{x},{y}\n" for x, y in targets.tolist()))
    assert main(["evaluate", f"run_dir={trained_run}", f"targets={csv}"]) == 0
    out_dir = trained_run / "evaluation" / "my targets-student"
    summary = json.loads((out_dir / "eval.json").read_text())
    assert summary["n_targets"] == 3 and summary["targets"] == targets.tolist()
    _, achieved = _closed_loop(load_policy(trained_run), targets)
    final = (achieved - targets[:, None]).norm(dim=-1)[:, -1]
    assert summary["final_distances"] == final.tolist()
    assert (out_dir / "trajectories.png").is_file()


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("x,y\n1,2\n3,4,5\n", r"bad\.csv row 3: 3 columns, expected 2"),
        ("1,2\n\n1,abc\n", r"bad\.csv row 3: 'abc' is not a finite number"),
        ("x,y\n1,nan\n", r"bad\.csv row 2: 'nan' is not a finite number"),
        ("", r"bad\.csv holds no targets"),
        ("x,y\n", r"bad\.csv holds no targets"),
    ],
)
def test_a_bad_csv_exits_2_naming_the_file_and_row(trained_run, tmp_path, capsys, content, message):
    csv = tmp_path / "bad.csv"
    csv.write_text(content)
    assert main(["evaluate", f"run_dir={trained_run}", f"targets={csv}"]) == CONFIG_ERROR
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("agrl evaluate: error: ")
    assert re.search(message, err)
    assert not (trained_run / "evaluation" / "bad").exists()


def test_missing_or_unreadable_files_are_one_line_errors(trained_run, tmp_path, capsys):
    run_dir = tmp_path / "run"
    with pytest.raises(ValueError, match="run directory .* does not exist"):
        load_policy(run_dir)
    run_dir.mkdir()
    with pytest.raises(ValueError, match=r"config\.yaml is missing"):
        load_policy(run_dir)
    (run_dir / "config.yaml").write_text("env: [unclosed\n")
    with pytest.raises(ValueError, match=r"config\.yaml is not a readable config: "):
        load_policy(run_dir)
    for name in ("config.yaml", "goal_model.pt"):
        shutil.copy(trained_run / name, run_dir / name)
    with pytest.raises(ValueError, match=r"actor\.pt is missing: run `agrl learn`"):
        load_policy(run_dir)
    with pytest.raises(ValueError, match=r"student\.pt is missing: run `agrl distill`"):
        load_policy(run_dir, "student")
    (run_dir / "actor.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match=r"actor\.pt is not a policy of this run's config: "):
        load_policy(run_dir)
    shutil.copy(trained_run / "student.pt", run_dir / "actor.pt")
    with pytest.raises(ValueError, match=r"actor\.pt is not a policy of this run's config: "):
        load_policy(run_dir)
    for args, message in (
        ([f"run_dir={run_dir}"], "actor.pt is not a policy"),
        ([f"run_dir={trained_run}", "policy=teacher"], "policy='teacher': expected one of"),
        ([f"run_dir={trained_run}", f"targets={tmp_path / 'none.csv'}"], "does not exist"),
        ([f"run_dir={trained_run}", "episodes=3"], "usage: agrl evaluate"),
        ([], "run_dir=DIR is required"),
    ):
        assert main(["evaluate", *args]) == CONFIG_ERROR
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and message in err
