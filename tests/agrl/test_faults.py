"""Learning killed at random moments, checkpoint writes included, resumes with ``resume=true``
to the numbers and logged streams of the uninterrupted run, and ``checkpoints/last`` is never
absent."""

import json
import os
import random
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from agrl.artifacts import read_csv
from agrl.cli import main
from agrl.evaluate import Evaluator
from agrl.learn import checkpoint, outputs
from agrl.modules import TD3Update

TIMING = ("seconds", "charts/SPS")
KILLS = 20
# Small enough that 2 x KILLS learning runs take about a minute: no waypoint evaluation, a
# replay buffer of the run's size (a checkpoint writes all of it).
FAST = ["env.waypoints.enabled=false", "learn.buffer_size=1280"]
# Calls at which learning is killed: its training steps, evaluations and writes, and every
# step of a checkpoint (torch.save, the manifest, the switch of `last`, the clean-up).
KILL_POINTS = [
    (TD3Update, "__call__"),
    (Evaluator, "__call__"),
    (outputs, "write_csv"),
    (outputs, "write_json"),
    (outputs, "write_torch"),
    (checkpoint, "write_json"),
    (checkpoint.torch, "save"),
    (checkpoint.os, "replace"),
    (Path, "symlink_to"),
    (checkpoint.shutil, "rmtree"),
]
LEARNING_CODE = ("agrl.learn.loop", "agrl.learn.checkpoint", "agrl.learn.outputs", "agrl.artifacts")
IN_CHECKPOINT = {"save", "replace", "symlink_to", "rmtree", "write_json"}


class Killed(KeyboardInterrupt):
    """The injected fault (a KeyboardInterrupt, as a Ctrl-C or a dying job would raise)."""


def _numbers(run_dir: Path) -> tuple[list, dict, dict]:
    """``metrics.csv`` and ``eval.json`` less the timings, and the csv logger's files (each
    row once: a resumed run logs again what followed its checkpoint)."""
    rows = [
        {k: v for k, v in r.items() if k not in TIMING} for r in read_csv(run_dir / "metrics.csv")
    ]
    scalars = run_dir / "logs" / "scalars"
    logged = {
        path.relative_to(scalars).as_posix(): path.read_text()
        for path in sorted(scalars.rglob("*.csv"))
        if path.relative_to(scalars).as_posix() != "charts/SPS.csv"
    }
    return rows, json.loads((run_dir / "eval.json").read_text()), logged


def _instrument(monkeypatch, calls: list[str], kill_at: int | None = None) -> None:
    """Wraps :data:`KILL_POINTS` to log each call made by learning's code (``agrl.learn`` and
    the writers of ``agrl.artifacts``) into ``calls`` and, at call number ``kill_at``, raise
    :class:`Killed` (before the call when it is even, after it when odd)."""
    for owner, name in KILL_POINTS:
        original = getattr(owner, name)

        def wrapper(*args, _original=original, _name=name, **kwargs):
            if sys._getframe(1).f_globals.get("__name__") not in LEARNING_CODE:
                return _original(*args, **kwargs)
            calls.append(_name)
            index = len(calls)
            if index == kill_at and kill_at % 2 == 0:
                raise Killed
            result = _original(*args, **kwargs)
            if index == kill_at:
                raise Killed
            return result

        monkeypatch.setattr(owner, name, wrapper)


def _learn(run_dir: Path, tiny: list[str], *extra: str) -> int:
    return main(["learn", f"run_dir={run_dir}", "cache=false", *tiny, *FAST, *extra])


def test_learning_killed_anywhere_resumes_to_the_same_numbers(
    tmp_path, discovered_dots, tiny, monkeypatch
):
    # The figures are redrawn at each evaluation and take most of a tiny run's time; the
    # numbers compared do not depend on them.
    monkeypatch.setattr(outputs, "save_trajectories_png", lambda *args, **kwargs: None)
    monkeypatch.setattr(outputs, "plot_learning_curve", lambda *args, **kwargs: None)
    whole = tmp_path / "whole"
    shutil.copytree(discovered_dots, whole)
    calls: list[str] = []
    with monkeypatch.context() as patch:
        _instrument(patch, calls)
        assert _learn(whole, tiny) == 0
    expected = _numbers(whole)
    assert expected[2]["train/reward.csv"].startswith("640,")
    checkpoint_calls = [i + 1 for i, name in enumerate(calls) if name in IN_CHECKPOINT]
    others = [i + 1 for i, name in enumerate(calls) if name not in IN_CHECKPOINT]
    rng = random.Random(0)
    kills = sorted(rng.sample(checkpoint_calls, KILLS // 2) + rng.sample(others, KILLS // 2))
    # `last` is complete from the first switch of the link on: the os.replace of `.last.tmp`.
    first_switch = next(i + 1 for i, name in enumerate(calls) if name == "symlink_to") + 1
    for kill_at in kills:
        run_dir = tmp_path / f"killed_at_{kill_at}"
        shutil.copytree(discovered_dots, run_dir)
        with monkeypatch.context() as patch:
            _instrument(patch, [], kill_at)
            with pytest.raises(Killed):
                _learn(run_dir, tiny)
        last = run_dir / "checkpoints" / "last"
        if kill_at > first_switch:
            assert (last / "manifest.json").is_file(), f"no complete checkpoint at {kill_at}"
        assert _learn(run_dir, tiny, "resume=true") == 0, f"killed at call {kill_at}"
        assert _numbers(run_dir) == expected, f"killed at call {kill_at} ({calls[kill_at - 1]})"
        shutil.rmtree(run_dir)


KILL_IN_CHECKPOINT = """
import os, signal, sys
from agrl.cli import main
from agrl.learn import checkpoint

original = checkpoint.write_json
def write_json(path, data):
    if path.name == "manifest.json" and "step-000000000640" not in str(path):
        os.kill(os.getpid(), signal.SIGKILL)  # no finally, no clean-up: a real kill
    return original(path, data)
checkpoint.write_json = write_json
sys.exit(main(sys.argv[1:]))
"""


def test_a_real_kill_inside_a_checkpoint_write_resumes(tmp_path, discovered_dots, tiny):
    whole, killed = tmp_path / "whole", tmp_path / "killed"
    for run_dir in (whole, killed):
        shutil.copytree(discovered_dots, run_dir)
    assert _learn(whole, tiny) == 0
    args = ["learn", f"run_dir={killed}", "cache=false", *tiny, *FAST]
    process = subprocess.run([sys.executable, "-c", KILL_IN_CHECKPOINT, *args], timeout=300)
    assert process.returncode == -9  # killed while writing its second checkpoint
    last = killed / "checkpoints" / "last"
    assert last.is_symlink() and os.readlink(last) == "step-000000000640"
    assert (last / "manifest.json").is_file()
    assert _learn(killed, tiny, "resume=true") == 0
    assert _numbers(killed) == _numbers(whole)


def test_a_changed_checkpoint_is_refused(
    tmp_path, discovered_dots, tiny, capsys, kill_after_first_checkpoint
):
    run_dir = tmp_path / "run"
    shutil.copytree(discovered_dots, run_dir)
    revive = kill_after_first_checkpoint()
    with pytest.raises(KeyboardInterrupt):
        _learn(run_dir, tiny)
    revive()
    state = run_dir / "checkpoints" / "last" / "state.pt"
    payload = torch.load(state, weights_only=False)
    payload["progress"]["frames"] += 1
    torch.save(payload, state)
    capsys.readouterr()
    assert _learn(run_dir, tiny, "resume=true") == 2
    err = capsys.readouterr().err.strip()
    assert str(state) in err and "changed" in err and len(err.splitlines()) == 1
