from pathlib import Path

import numpy as np
import pytest
from hydra import compose, initialize_config_module
from omegaconf import DictConfig
from PIL import Image

from agrl.conf.schema import lever_overrides, with_lever_defaults

# A small open room around the start pose: goals are reachable in a few steps (with the mse
# reward's learning settings, experiment=dots_distill).
OPEN_ROOM = [
    "experiment=dots_distill",
    "env.max_steps=30",
    "env.start=[500.0,500.0,0.0]",
    "explore.env_steps=9600",
    "explore.num_envs=16",
    "explore.explore_steps=30",
    "goal_space.train.epochs=150",
    "goal_space.train.lr=1e-3",
    "goal_space.train.batch_size=64",
    "learn.num_envs=32",
    "learn.warmup_frames=1920",
    "learn.batch_size=256",
    "learn.eval_targets=64",
]


# A whole pipeline in seconds: two learning batches, evaluated and checkpointed after each
# (experiment=dots_distill, so `agrl run` ends with distillation).
TINY_PIPELINE = [
    "experiment=dots_distill",
    "explore.env_steps=6400",
    "explore.num_envs=32",
    "explore.explore_steps=40",
    "env.max_steps=40",
    "goal_space.train.epochs=10",
    "learn.env_steps=1280",
    "learn.num_envs=16",
    "learn.warmup_frames=640",
    "learn.eval_every=640",
    "learn.checkpoint_every=640",
    "learn.eval_targets=16",
    "learn.batch_size=64",
    "distill.iterations=1",
    "distill.num_envs=8",
    "distill.steps_per_iteration=5",
]


@pytest.fixture(scope="session")
def tiny() -> list[str]:
    """Overrides of a pipeline of a few seconds on `dots`."""
    return list(TINY_PIPELINE)


def _compose(*overrides: str) -> DictConfig:
    with initialize_config_module("agrl.conf", version_base=None):
        return with_lever_defaults(compose("config", overrides=lever_overrides(list(overrides))))


@pytest.fixture(scope="session")
def compose_config():
    """Composes agrl's Hydra config with overrides, as the CLI does."""
    return _compose


@pytest.fixture(scope="session")
def open_room_map(tmp_path_factory) -> Path:
    image = np.zeros((600, 600), dtype=np.uint8)
    image[440:561, 440:561] = 255
    path = tmp_path_factory.mktemp("maps") / "open_room.png"
    Image.fromarray(image).save(path)
    return path


@pytest.fixture(scope="session")
def open_room(open_room_map) -> list[str]:
    """Overrides of a tiny pipeline on the open room."""
    return [f"env.map={open_room_map}", *OPEN_ROOM]


@pytest.fixture(scope="session")
def room_run(tmp_path_factory, open_room) -> Path:
    """The open room explored and discovered once; tests copy it before learning."""
    from agrl.discover import run_discover
    from agrl.explore import run_explore

    run_dir = tmp_path_factory.mktemp("room")
    cfg = _compose(*open_room)
    run_explore(cfg, run_dir)
    run_discover(cfg, run_dir)
    return run_dir


@pytest.fixture(scope="session")
def discovered_dots(tmp_path_factory, tiny) -> Path:
    """`dots` explored and discovered once through `agrl run` with the tiny budgets;
    tests copy it before changing it."""
    from agrl.cli import main

    run_dir = tmp_path_factory.mktemp("discovered_dots")
    args = ["run", f"run_dir={run_dir}", "run_stages=[explore,discover]", "cache=false"]
    assert main([*args, *tiny]) == 0
    return run_dir


@pytest.fixture
def kill_after_first_checkpoint(monkeypatch):
    """``arm()`` makes learning die (KeyboardInterrupt) right after its next checkpoint and
    returns ``revive()``, which lets later runs checkpoint normally again."""
    from agrl import learn

    original_save = learn.Checkpointer.save

    def save_then_die(self, *args):
        original_save(self, *args)
        raise KeyboardInterrupt

    def arm():
        monkeypatch.setattr(learn.Checkpointer, "save", save_then_die)
        return lambda: monkeypatch.setattr(learn.Checkpointer, "save", original_save)

    return arm
