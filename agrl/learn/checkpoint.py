"""The learning stage's checkpoints: the whole training state, written atomically, so that
``resume=true`` continues a killed run to the numbers of an uninterrupted one."""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
from pathlib import Path
from typing import Any

import torch
from torchrl.collectors import Collector
from torchrl.data import TensorDictReplayBuffer

from agrl.artifacts import file_hashes, write_json
from agrl.learn.factories import Agent
from agrl.learn.selection import ActorSelection
from agrl.modules._checksum import sha256_file

CHECKPOINT_DIR = "checkpoints"
MANIFEST = "manifest.json"  # a checkpoint's files and their SHA-256


@dataclasses.dataclass
class Progress:
    """The training loop's own counters (checkpointed with the rest)."""

    frames: int = 0
    updates: int = 0
    seconds: float = 0.0
    next_eval: int = 0
    next_checkpoint: int = 0
    rows: list = dataclasses.field(default_factory=list)
    results: dict = dataclasses.field(default_factory=dict)  # the last evaluation's, as dicts


class Checkpointer:
    """The whole training state in ``checkpoints/``, so that ``resume=true`` continues a
    killed run to the numbers of an uninterrupted one.

    Each checkpoint is written whole into a folder of its own (``step-<env steps>/``), its
    files' SHA-256 listed last in ``manifest.json``; then the symbolic link
    ``checkpoints/last`` is switched to it in one atomic rename, and older folders are
    removed. ``last`` thus always names a complete checkpoint, whenever the run is killed
    (a checkpoint of the old layout, a plain ``last/`` folder, is moved aside once), and a
    checkpoint whose files do not match its manifest is refused on load.
    """

    def __init__(self, run_dir: Path) -> None:
        self.root = run_dir / CHECKPOINT_DIR
        self.path = self.root / "last"

    def exists(self) -> bool:
        return (self.path / "state.pt").is_file()

    def save(self, state: dict[str, Any], buffer: TensorDictReplayBuffer, frames: int) -> None:
        folder = self.root / f"step-{frames:012d}"
        shutil.rmtree(folder, ignore_errors=True)  # a partial one, from a run killed here
        folder.mkdir(parents=True)
        buffer.dumps(folder / "replay_buffer")
        torch.save(state, folder / "state.pt")
        write_json(folder / MANIFEST, file_hashes(folder, folder))
        if self.path.is_dir() and not self.path.is_symlink():
            os.replace(self.path, self.root / "step-old-layout")
        link = self.root / ".last.tmp"
        link.unlink(missing_ok=True)
        link.symlink_to(folder.name, target_is_directory=True)
        os.replace(link, self.path)
        for old in self.root.glob("step-*"):
            if old != folder:
                shutil.rmtree(old, ignore_errors=True)

    def load(self, buffer: TensorDictReplayBuffer) -> dict[str, Any]:
        """Loads ``last`` into ``buffer`` and returns its state, after checking its files.

        Raises:
            ValueError: a file of the checkpoint is missing or differs from its manifest.
        """
        manifest = self.path / MANIFEST
        if manifest.is_file():
            for name, digest in json.loads(manifest.read_text()).items():
                path = self.path / name
                if not path.is_file() or sha256_file(path) != digest:
                    state = "missing" if not path.is_file() else "changed since it was written"
                    raise ValueError(
                        f"checkpoint file {path} is {state}: delete {self.root} to train "
                        "from the start"
                    )
        buffer.loads(self.path / "replay_buffer")
        # On the CPU: generator states must be CPU tensors, and every part copies its state
        # onto its own device when loading it.
        return torch.load(self.path / "state.pt", map_location="cpu", weights_only=False)


def training_state(
    agent: Agent,
    collector: Collector,
    env: Any,
    guide: Any,
    selection: ActorSelection | None,
    progress: Progress,
    visited: TensorDictReplayBuffer | None = None,
) -> dict[str, Any]:
    """Everything a checkpoint holds besides the replay buffer."""
    state = {
        "update": agent.update.state_dict(),
        "policy": agent.policy.state_dict(),
        "collector": collector.state_dict(),
        "base_env": env.base_env.state_dict(),
        "torch_rng": torch.get_rng_state(),
        "progress": dataclasses.asdict(progress),
    }
    if env.device.type == "cuda":  # the exploration and target-policy noise draw on it
        state["cuda_rng"] = torch.cuda.get_rng_state(env.device)
    if guide is not None:
        state["guide_rng"] = guide.rng_state()
    if selection is not None:
        state["selection"] = selection.state
    if visited is not None:
        state["visited_states"] = visited.state_dict()
    return state


def restore_training_state(
    state: dict[str, Any],
    agent: Agent,
    collector: Collector,
    env: Any,
    guide: Any,
    selection: ActorSelection | None,
    visited: TensorDictReplayBuffer | None = None,
) -> Progress:
    """Puts a checkpoint's state back into the parts and returns its progress."""
    agent.update.load_state_dict(state["update"])
    agent.policy.load_state_dict(state["policy"])
    collector.load_state_dict(state["collector"])
    env.base_env.load_state_dict(state["base_env"])
    torch.set_rng_state(state["torch_rng"])
    if "cuda_rng" in state and env.device.type == "cuda":
        torch.cuda.set_rng_state(state["cuda_rng"], env.device)
    if guide is not None:
        guide.set_rng_state(state["guide_rng"])
    if selection is not None and "selection" in state:
        selection.state = state["selection"]
    if visited is not None and "visited_states" in state:
        visited.load_state_dict(state["visited_states"])
    return Progress(**state["progress"])
