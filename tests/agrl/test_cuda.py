"""The config's ``device``: every stage on CUDA (skipped without a CUDA device), and the files
of a run trained on CUDA loading and acting on a machine without one (run everywhere).

A run on a GPU writes its ``.pt`` files with CUDA tensors, which ``torch.load`` refuses on a
machine without CUDA unless told where to put them. The tests below that run everywhere
rewrite a CPU run's files as a GPU writes them (every tensor tagged ``cuda:0``) and hide any
CUDA device, so that they check the loading path of a CUDA-trained run on any machine.
"""

import json
import shutil
from pathlib import Path

import pytest
import torch
from omegaconf import OmegaConf
from tensordict import TensorDict
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

from agrl import load_policy
from agrl.artifacts import file_hashes, read_csv, write_json
from agrl.cli import CONFIG_ERROR, main
from agrl.evaluate import Evaluator
from agrl.learn import MANIFEST, Checkpointer
from agrl.modules import IdentityGoalModel, load_goal_model
from agrl.pipeline import STAGES
from agrl.run_dirs import STAGE_DIR

requires_cuda = pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
METRICS = ("success", "final_distance_mean", "final_distance_median", "sum_sq_error", "n_targets")
# The arm's whole pipeline in seconds (its exp reward, VAE and HER: experiment=arm).
TINY_ARM = [
    "env=arm_capsule",
    "experiment=arm",
    "env.max_steps=20",
    "explore.env_steps=6400",
    "explore.num_envs=32",
    "explore.explore_steps=20",
    "goal_space.train.epochs=10",
    "learn.env_steps=960",
    "learn.num_envs=16",
    "learn.warmup_frames=320",
    "learn.eval_targets=16",
    "learn.batch_size=64",
]


def _as_if_written_on_cuda(path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Rewrites the torch file ``path`` as a run on a GPU writes it: every tensor tagged as
    living on ``cuda:0``."""
    payload = torch.load(path, map_location="cpu", weights_only=False)
    with monkeypatch.context() as patch:
        patch.setattr(torch.serialization, "location_tag", lambda storage: "cuda:0")
        torch.save(payload, path)


def _without_cuda(monkeypatch: pytest.MonkeyPatch) -> None:
    """Makes this machine one without a CUDA device, for torch and agrl alike."""
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    monkeypatch.setattr(torch.cuda, "device_count", lambda: 0)


def _devices(module: torch.nn.Module) -> set[str]:
    return {t.device.type for t in (*module.parameters(), *module.buffers())}


@pytest.fixture(scope="module")
def trained_dots(discovered_dots, tiny, tmp_path_factory) -> Path:
    """A whole tiny `agrl run` on `dots` on the CPU: the learned actor and the student."""
    run_dir = tmp_path_factory.mktemp("trained") / "run"
    shutil.copytree(discovered_dots, run_dir)
    once = ["learn.eval_every=1280", "learn.checkpoint_every=1280"]  # at the end only
    assert main(["run", f"run_dir={run_dir}", *tiny, *once, "cache=false"]) == 0
    return run_dir


def test_a_run_trained_on_cuda_loads_and_evaluates_on_a_machine_without_one(
    trained_dots, tmp_path, monkeypatch, capsys
):
    run_dir = tmp_path / "run"
    shutil.copytree(trained_dots, run_dir)
    for name in ("goal_model.pt", "actor.pt", "student.pt"):
        _as_if_written_on_cuda(run_dir / name, monkeypatch)
    config = OmegaConf.load(run_dir / "config.yaml")
    config.device = "cuda"
    OmegaConf.save(config, run_dir / "config.yaml")
    _without_cuda(monkeypatch)
    with pytest.raises(RuntimeError, match="CUDA"):  # the files hold CUDA tensors
        torch.load(run_dir / "actor.pt", weights_only=True)

    for which in ("actor", "student"):
        agent = load_policy(run_dir, which)
        assert agent.cfg.device == "cpu" and _devices(agent) == {"cpu"}
    # The student acts as in the run's own evaluation, to the last bit.
    assert main(["evaluate", f"run_dir={run_dir}"]) == 0
    assert "on the CPU" in capsys.readouterr().out
    summary = json.loads((run_dir / "evaluation" / "held_out-student" / "eval.json").read_text())
    recorded = json.loads((trained_dots / "distill.json").read_text())["student"]
    assert {k: summary[k] for k in METRICS} == {k: recorded[k] for k in METRICS}


def test_a_checkpoint_written_on_cuda_loads_on_the_cpu(tmp_path, monkeypatch):
    def buffer() -> TensorDictReplayBuffer:
        return TensorDictReplayBuffer(storage=LazyTensorStorage(8), batch_size=2)

    written = buffer()
    written.extend(TensorDict(x=torch.arange(4.0), batch_size=[4]))
    checkpointer = Checkpointer(tmp_path)
    state = {"weights": torch.arange(3.0), "torch_rng": torch.get_rng_state()}
    checkpointer.save(state, written, frames=4)
    folder = checkpointer.path.resolve()
    _as_if_written_on_cuda(folder / "state.pt", monkeypatch)
    hashes = file_hashes(folder, folder)
    del hashes[MANIFEST]
    write_json(folder / MANIFEST, hashes)
    _without_cuda(monkeypatch)

    restored = buffer()
    loaded = checkpointer.load(restored)
    assert torch.equal(loaded["weights"], state["weights"])
    # Generators take only CPU states.
    assert loaded["torch_rng"].device.type == "cpu"
    assert torch.equal(restored[:]["x"], torch.arange(4.0))


@pytest.mark.parametrize(
    ("device", "cuda_devices", "message"),
    [
        ("cuda", 0, "device='cuda': this machine has no CUDA device (use device=cpu)"),
        ("cuda:3", 2, "device='cuda:3': this machine has 2 CUDA device(s)"),
        ("gpu", 0, "device='gpu': expected cpu, cuda or cuda:N"),
    ],
)
def test_a_device_this_machine_lacks_is_refused_before_any_stage_runs(
    tmp_path, capsys, monkeypatch, device, cuda_devices, message
):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: cuda_devices > 0)
    monkeypatch.setattr(torch.cuda, "device_count", lambda: cuda_devices)
    run_dir = tmp_path / "run"
    assert main(["run", f"run_dir={run_dir}", f"device={device}"]) == CONFIG_ERROR
    assert message in capsys.readouterr().err
    assert not (run_dir / STAGE_DIR).exists()


# ---------------------------------------------------------------- on a CUDA device


@pytest.fixture(scope="module")
def cuda_run(tiny, tmp_path_factory) -> Path:
    """The tiny `agrl run` on `dots` (explore, discover, learn, distill) on CUDA."""
    run_dir = tmp_path_factory.mktemp("cuda") / "run"
    assert main(["run", f"run_dir={run_dir}", *tiny, "device=cuda", "cache=false"]) == 0
    return run_dir


@requires_cuda
def test_every_stage_runs_on_cuda_and_its_files_load_anywhere(cuda_run, monkeypatch):
    for name in ("actor.pt", "student.pt"):  # trained on the GPU
        state = torch.load(cuda_run / name, weights_only=True)
        assert {t.device.type for t in state.values()} == {"cuda"}
    assert _devices(load_goal_model(cuda_run / "goal_model.pt", device="cuda")) == {"cuda"}
    agent = load_policy(cuda_run)  # the run's device
    assert agent.kind == "student" and _devices(agent) == {"cuda"}
    # The evaluation of the loaded student is the distillation's own, to the last bit.
    result, rollout = Evaluator(agent.cfg, agent.goal_model, waypoints=False)(agent, 0)
    assert rollout.device.type == "cuda"
    recorded = json.loads((cuda_run / "distill.json").read_text())["student"]
    assert {k: getattr(result, k) for k in METRICS} == {k: recorded[k] for k in METRICS}
    on_cpu = load_policy(cuda_run, device="cpu")
    assert _devices(on_cpu) == {"cpu"}
    assert Evaluator(on_cpu.cfg, on_cpu.goal_model, waypoints=False)(on_cpu, 0)[0].n_targets == 16
    with monkeypatch.context() as patch:
        _without_cuda(patch)
        assert _devices(load_policy(cuda_run, "actor")) == {"cpu"}
    assert main(["evaluate", f"run_dir={cuda_run}", "policy=actor"]) == 0


@requires_cuda
def test_a_killed_cuda_run_resumes_to_the_uninterrupted_numbers(
    cuda_run, tmp_path, tiny, kill_after_first_checkpoint
):
    killed = tmp_path / "killed"
    shutil.copytree(cuda_run, killed)  # the same exploration and goal model
    for name in (*STAGES["learn"].outputs, "checkpoints", f"{STAGE_DIR}/learn.json"):
        path = killed / name
        if path.is_dir():
            shutil.rmtree(path)
        else:
            path.unlink(missing_ok=True)
    args = ["run", f"run_dir={killed}", *tiny, "device=cuda", "run_stages=[learn]", "cache=false"]
    revive = kill_after_first_checkpoint()
    with pytest.raises(KeyboardInterrupt):
        main(args)
    revive()
    assert not (killed / "eval.json").exists()
    assert main([*args, "resume=true"]) == 0

    def untimed(run_dir: Path) -> list[dict[str, str]]:
        rows = read_csv(run_dir / "metrics.csv")
        return [{k: v for k, v in r.items() if k not in ("seconds", "charts/SPS")} for r in rows]

    assert len(untimed(killed)) == 2 and untimed(killed) == untimed(cuda_run)
    expected = json.loads((cuda_run / "eval.json").read_text())
    assert json.loads((killed / "eval.json").read_text()) == expected


@requires_cuda
@pytest.mark.parametrize(
    "overrides",
    [
        ["explore.num_states=2000", "goal_space=vqvae", "goal_space.train.epochs=3"],
        ["env=arm_capsule", "explore.num_states=500", "goal_space=joint"],  # nothing to train
    ],
    ids=["dots-uniform-vqvae", "arm-uniform-joint"],
)
def test_the_other_explorations_and_goal_spaces_run_on_cuda(tmp_path, overrides):
    run_dir = tmp_path / "run"
    stages = ["explore=uniform", "run_stages=[explore,discover]", "cache=false"]
    assert main(["run", f"run_dir={run_dir}", *stages, *overrides, "device=cuda"]) == 0
    assert json.loads((run_dir / "discover.json").read_text())["n_prior_samples"] > 0


@requires_cuda
def test_the_arm_pipeline_runs_on_cuda(tmp_path):
    run_dir = tmp_path / "arm"
    assert main(["run", f"run_dir={run_dir}", *TINY_ARM, "device=cuda", "cache=false"]) == 0
    evaluation = json.loads((run_dir / "eval.json").read_text())
    assert evaluation["n_targets"] == 16 and 0.0 <= evaluation["success"] <= 1.0
    agent = load_policy(run_dir)
    assert agent.pose_key == "achieved_goal" and _devices(agent) == {"cuda"}
    env = agent.make_env(4)
    assert env.device.type == "cuda"  # MuJoCo steps on the CPU, the tensors follow the policy
    td = env.base_env.reset()
    targets = env.base_env.sample_valid_goals(4, torch.Generator().manual_seed(0))
    action = agent.act(td["observation"], targets, pose=td[agent.pose_key])
    assert action.device.type == "cuda" and action.shape == (4, 7)


@requires_cuda
@pytest.mark.parametrize("env", ["diffdrive_dots", "arm_capsule"])
def test_the_held_out_targets_are_the_same_on_every_device(compose_config, env):
    targets = {}
    for device in ("cpu", "cuda"):
        cfg = compose_config(f"env={env}", f"device={device}", "learn.eval_targets=8")
        goal_dim = 2 if env == "diffdrive_dots" else 7
        model = IdentityGoalModel(goal_dim, low=[-4.0] * goal_dim, high=[600.0] * goal_dim)
        evaluator = Evaluator(cfg, model.to(device), waypoints=False)
        assert evaluator.targets.device.type == device
        targets[device] = evaluator.targets.cpu()
    assert torch.equal(targets["cpu"], targets["cuda"])
