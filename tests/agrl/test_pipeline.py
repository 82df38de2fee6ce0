import dataclasses
import json
import re
import shutil

import numpy as np
import pytest
from PIL import Image

from agrl.artifacts import read_csv
from agrl.cli import CONFIG_ERROR, main
from agrl.pipeline import STAGES, Pipeline


def _statuses(output: str) -> dict[str, str]:
    """Stage -> status, from the summary table printed by ``agrl run``."""
    return dict(re.findall(r"^(explore|discover|learn)\s+(ran|cached|done)\b", output, re.M))


def test_a_second_run_reuses_exploration_and_discovery(tmp_path, capsys, tiny):
    assert main(["run", f"run_dir={tmp_path / 'mse'}", *tiny]) == 0
    assert _statuses(capsys.readouterr().out) == {
        "explore": "ran",
        "discover": "ran",
        "learn": "ran",
    }
    assert main(["run", f"run_dir={tmp_path / 'log'}", *tiny, "reward=log"]) == 0
    out = capsys.readouterr().out
    assert _statuses(out) == {"explore": "cached", "discover": "cached", "learn": "ran"}
    assert "explore   cached" in out and "cells=" in out  # the cached result is shown too
    for name in ("archive/agrl_archive.json", "goal_model.pt", "exploration.png"):
        assert (tmp_path / "mse" / name).read_bytes() == (tmp_path / "log" / name).read_bytes()
    # In the same run directory, a finished stage is not even copied again.
    assert main(["run", f"run_dir={tmp_path / 'log'}", *tiny, "reward=log"]) == 0
    assert set(_statuses(capsys.readouterr().out).values()) == {"done"}


def test_a_changed_input_invalidates_the_stages_after_it(tmp_path, compose_config, tiny):
    first = Pipeline(compose_config(*tiny), tmp_path)
    first.run(["explore", "discover"])
    keys = {name: first.key(name) for name in ("explore", "discover", "learn")}
    other_goal_space = Pipeline(compose_config(*tiny, "goal_space.model.latent_dim=3"), tmp_path)
    assert other_goal_space.key("explore") == keys["explore"]
    assert other_goal_space.key("discover") != keys["discover"]
    learn_only = Pipeline(compose_config(*tiny, "env.success_threshold=5"), tmp_path)
    assert learn_only.key("explore") == keys["explore"]  # read by learning alone
    assert learn_only.key("learn") != keys["learn"]
    # A new exploration changes the key of everything downstream.
    outcome = Pipeline(compose_config(*tiny, "seed=1"), tmp_path).run(["explore"])[0]
    assert outcome.status == "ran"
    assert first.key("discover") != keys["discover"]


def test_a_killed_run_resumes_to_the_uninterrupted_numbers(
    tmp_path, capsys, tiny, kill_after_first_checkpoint
):
    assert main(["run", f"run_dir={tmp_path / 'whole'}", *tiny]) == 0
    killed = tmp_path / "killed"
    revive = kill_after_first_checkpoint()  # killed right after the first checkpoint
    with pytest.raises(KeyboardInterrupt):
        main(["run", f"run_dir={killed}", *tiny, "cache=false"])
    revive()
    assert not (killed / "eval.json").exists()
    capsys.readouterr()
    assert main(["run", f"run_dir={killed}", *tiny, "cache=false", "resume=true"]) == 0
    assert _statuses(capsys.readouterr().out) == {
        "explore": "done",
        "discover": "done",
        "learn": "ran",
    }
    whole, resumed = (read_csv(d / "metrics.csv") for d in (tmp_path / "whole", killed))
    timing = ("seconds", "charts/SPS")
    assert len(whole) == 2
    assert [{k: v for k, v in r.items() if k not in timing} for r in resumed] == [
        {k: v for k, v in r.items() if k not in timing} for r in whole
    ]
    eval_json = (tmp_path / "whole" / "eval.json").read_text()
    assert json.loads((killed / "eval.json").read_text()) == json.loads(eval_json)


def test_resuming_with_other_overrides_is_a_clear_error(tmp_path, monkeypatch, capsys, tiny):
    def killed_while_learning(cfg, run_dir, logger):
        raise KeyboardInterrupt

    learn = dataclasses.replace(STAGES["learn"], run=killed_while_learning)
    monkeypatch.setitem(STAGES, "learn", learn)
    with pytest.raises(KeyboardInterrupt):
        main(["run", f"run_dir={tmp_path}", *tiny])
    code = main(["run", f"run_dir={tmp_path}", *tiny, "reward=log", "resume=true"])
    assert code == CONFIG_ERROR
    assert "started with another config" in capsys.readouterr().err


def test_resume_without_a_run_dir_continues_the_latest_run(tmp_path, monkeypatch, capsys, tiny):
    monkeypatch.chdir(tmp_path)
    assert main(["explore", *tiny]) == 0
    (first,) = (tmp_path / "runs").glob("20*")
    assert main(["run", *tiny, "resume=true"]) == 0
    out = capsys.readouterr().out
    assert f"run directory: {first}" in out
    assert _statuses(out) == {"explore": "done", "discover": "ran", "learn": "ran"}


@pytest.fixture
def edit_source(monkeypatch):
    """``edit(name)`` makes the code fingerprint read the agrl source file ``name`` (e.g.
    ``"loop.py"`` of ``agrl/learn/``) with a line appended, as if it had been edited."""
    from agrl import fingerprint

    original = fingerprint.read_source

    def edit(folder: str, name: str) -> None:
        def read(path):
            data = original(path)
            return (
                data + b"\n# edited\n" if (path.parent.name, path.name) == (folder, name) else data
            )

        monkeypatch.setattr(fingerprint, "read_source", read)
        fingerprint.code_fingerprint.cache_clear()

    yield edit
    monkeypatch.undo()
    fingerprint.code_fingerprint.cache_clear()


def test_edited_code_and_maps_invalidate_exactly_the_stages_that_depend_on_them(
    tmp_path, compose_config, tiny, open_room_map, edit_source
):
    room = tmp_path / "room.png"
    shutil.copy(open_room_map, room)
    cfg = compose_config(*tiny, f"env.map={room}", "env.start=[500.0,500.0,0.0]")
    pipeline = Pipeline(cfg, tmp_path / "run")
    first = pipeline.run(["explore", "discover", "learn"])
    keys = {name: pipeline.key(name) for name in STAGES}

    def changed() -> set[str]:
        return {name for name in STAGES if pipeline.key(name) != keys[name]}

    edit_source("learn", "loop.py")  # read by learning and distillation (which imports it)
    assert changed() == {"learn", "distill"}
    edit_source("report", "cli.py")  # agrl.report: read by no stage
    assert changed() == set()
    edit_source("goals", "vae.py")  # agrl.modules.goals: every stage imports it
    assert changed() == set(STAGES)
    edit_source("agrl", "no_such_file.py")
    assert changed() == set()
    # A map edited at the same path: a wall through the room (every stage runs on the map).
    image = np.array(Image.open(room))
    image[440:561, 470:480] = 0
    Image.fromarray(image).save(room)
    assert changed() == set(STAGES)
    again = Pipeline(cfg, tmp_path / "other_run").run(["explore"])[0]
    assert again.status == "ran"  # not served from the cache with the old map's archive
    assert again.result["cells"] != first[0].result["cells"]


@pytest.mark.parametrize("module", ["agrl.explore", "agrl.learn", "agrl.distill"])
def test_a_stages_code_files_do_not_depend_on_the_order_imports_are_walked(monkeypatch, module):
    # The walk takes each file's imports from a set, whose order changes with the process's
    # hash seed: a file reached both as a module and inside a package must keep one name.
    from agrl import fingerprint

    walked = fingerprint._imported

    def in_order(reverse):
        monkeypatch.setattr(
            fingerprint, "_imported", lambda *a: sorted(walked(*a), reverse=reverse)
        )
        return fingerprint.code_files(module)

    assert in_order(False) == in_order(True)
