"""Bad input in a setting, a file or a run directory: exit 2, one line naming the key or the
file at fault, no traceback, and nothing the user made is changed."""

import json
import shutil

import pytest

from agrl.cli import CONFIG_ERROR, main


def _refused(capsys, *named: str) -> str:
    """The one-line error of a refused command, checked to name each of ``named``."""
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err
    assert len(err.splitlines()) == 1, err
    for name in named:
        assert name in err, err
    return err


@pytest.fixture
def run_dir(tmp_path, discovered_dots):
    """A private copy of an explored and discovered run directory of `dots`."""
    copy = tmp_path / "run"
    shutil.copytree(discovered_dots, copy)
    return copy


def test_bad_command_lines(tmp_path, capsys):
    assert main(["fly"]) == CONFIG_ERROR
    _refused(capsys, "unknown stage 'fly'")
    # A key that is not in the config at all: Hydra refuses it as it composes.
    assert main(["explore", "explore.no_such_key=1", f"run_dir={tmp_path}"]) == CONFIG_ERROR
    _refused(capsys, "explore.no_such_key: unknown key: explore has no setting 'no_such_key'")
    assert main(["explore", "env.map=/no/such/map.png", f"run_dir={tmp_path / 'x'}"]) == 2
    _refused(capsys, "neither a built-in map")


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("explore.env_steps=abc", "explore.env_steps='abc': expected an integer"),
        ("learn.num_envs=2.5", "learn.num_envs=2.5: expected an integer >= 1"),
        ("learn.gamma=[0.9]", "learn.gamma=[0.9]: expected a number in [0, 1]"),
        ("learn.her=maybe", "learn.her='maybe': expected null (off) or its settings"),
        ("learn.loss_function=huber", "learn.loss_function='huber': expected one of l2, "),
        ("learn.start=anywhere", "learn.start='anywhere': expected one of fixed, archive"),
        ("distill.teacher=oracle", "distill.teacher='oracle': expected one of "),
        ("learn.her={ratio:1.5}", "learn.her.ratio=1.5: expected a number in [0, 1]"),
        ("distill.start=anywhere", "distill.start='anywhere': expected one of "),
        ("distill.beta_decay=2", "distill.beta_decay=2.0: expected a number in [0, 1]"),
        ("distill.beta_decay=-0.5", "distill.beta_decay=-0.5: expected a number in [0, 1]"),
        # TorchRL reads a negative total as unbounded: this trained forever.
        ("learn.env_steps=-100", "learn.env_steps=-100: expected an integer >= 1"),
        # ... and this finished "successfully" with NaN losses.
        ("learn.batch_size=0", "learn.batch_size=0: expected an integer >= 1"),
        ("seed=-1", "seed=-1: expected an integer >= 0"),
        ("threads=0", "threads=0: expected an integer >= 1"),
        ("explore.repeat_action_prob=1", "explore.repeat_action_prob=1.0: expected a number in"),
        ("explore.selection=best", "explore.selection='best': expected one of "),
        ("goal_space.model.latent_dim=0", "goal_space.model.latent_dim=0: expected an integer"),
        ("goal_space.model.hidden_sizes=[64,-1]", "goal_space.model.hidden_sizes=[64, -1]: "),
        ("goal_space.model.hidden_sizes=[64,x]", "goal_space.model.hidden_sizes[1]: Value 'x'"),
        ("threads=abc", "threads='abc': expected an integer >= 1"),
        ("goal_space.train.lr=0", "goal_space.train.lr=0.0: expected a number > 0"),
        ("env.max_steps=0", "env.max_steps=0: expected an integer >= 1"),
        ("env.cell.kind=hexagon", "env.cell.kind='hexagon': expected one of distance, grid"),
        ("reward_sigma2=0", "reward_sigma2=0.0: expected a number > 0"),
        ("reward=huber", "reward='huber': expected one of distance, exp, log, mse"),
        ("env=mars", "env='mars': expected one of arm_capsule, diffdrive, diffdrive_alley, "),
        ("experiment=mine", "experiment='mine': expected one of alley, arm, arm_her, "),
        ("+learn.lr=0.1", "learn.lr: unknown key"),
    ],
)
def test_a_bad_value_is_refused_before_any_stage_runs(tmp_path, capsys, override, message):
    assert main(["run", f"run_dir={tmp_path}", override]) == CONFIG_ERROR
    _refused(capsys, message)
    assert not (tmp_path / "archive").exists()


def test_right_types_in_other_spellings_are_accepted(compose_config):
    from agrl.conf.schema import config_errors

    fine = compose_config("learn.gamma=1", "goal_space.model.decoder_log_var_clamp=null")
    assert config_errors(fine) == []  # an int for a float; null for an option


def test_every_shipped_configuration_fits_the_schema(compose_config):
    from agrl.conf.schema import config_errors

    for env in ("diffdrive_dots", "diffdrive_maze", "diffdrive_alley", "arm_capsule"):
        for space in ("vae", "vqvae", "joint"):
            for explore in ("go_explore", "random_walk", "uniform"):
                for logger in ("csv", "wandb", "none"):
                    choices = [f"env={env}", f"goal_space={space}", f"explore={explore}"]
                    assert config_errors(compose_config(*choices, f"logger={logger}")) == []


def test_discover_without_an_archive(tmp_path, capsys):
    assert main(["discover", f"run_dir={tmp_path}"]) == CONFIG_ERROR
    _refused(capsys, str(tmp_path / "archive"), "agrl explore")


def test_a_truncated_archive_is_refused_and_left_as_it_is(run_dir, capsys, tiny):
    memmap = run_dir / "archive" / "achieved_goal.memmap"
    data = memmap.read_bytes()
    memmap.write_bytes(data[: len(data) // 2])
    for stage in ("explore", "discover"):  # an archive handed in without its records
        (run_dir / "stages" / f"{stage}.json").unlink()
    assert main(["discover", f"run_dir={run_dir}", *tiny]) == CONFIG_ERROR
    _refused(capsys, str(memmap), "truncated")
    assert memmap.read_bytes() == data[: len(data) // 2]  # not grown back, not zero-filled


def test_an_input_changed_since_its_stage_wrote_it_is_refused(run_dir, capsys, tiny):
    memmap = run_dir / "archive" / "achieved_goal.memmap"
    data = bytearray(memmap.read_bytes())
    data[0] ^= 1
    memmap.write_bytes(bytes(data))
    assert main(["learn", f"run_dir={run_dir}", *tiny]) == CONFIG_ERROR
    _refused(capsys, str(memmap), "has changed since the stage wrote it", "agrl explore")
    assert memmap.read_bytes() == bytes(data)


def test_a_corrupted_goal_model_is_refused(run_dir, capsys, tiny):
    model = run_dir / "goal_model.pt"
    model.write_bytes(model.read_bytes()[:100])
    (run_dir / "stages" / "discover.json").unlink()  # handed in without its record
    assert main(["learn", f"run_dir={run_dir}", *tiny]) == CONFIG_ERROR
    _refused(capsys, str(model))


def test_learning_without_a_goal_model_says_which_stage_to_run(run_dir, capsys, tiny):
    (run_dir / "goal_model.pt").unlink()
    assert main(["learn", f"run_dir={run_dir}", *tiny]) == CONFIG_ERROR
    _refused(capsys, str(run_dir / "goal_model.pt"), "agrl discover")


def test_a_stage_whose_output_was_deleted_runs_again(run_dir, capsys, tiny):
    (run_dir / "goal_model.pt").unlink()
    assert main(["discover", f"run_dir={run_dir}", *tiny]) == 0
    assert "discover  ran" in capsys.readouterr().out
    assert (run_dir / "goal_model.pt").is_file()


def test_resume_refuses_a_stage_whose_output_was_deleted(run_dir, capsys, tiny):
    (run_dir / "goal_model.pt").unlink()
    assert main(["discover", f"run_dir={run_dir}", "resume=true", *tiny]) == CONFIG_ERROR
    _refused(capsys, "resume=true", str(run_dir / "goal_model.pt"), "is missing")


@pytest.mark.parametrize("content", ["[1, 2, 3]", '{"key": 3}', "not json {"])
def test_a_stage_record_that_is_not_one(run_dir, capsys, tiny, content):
    record = run_dir / "stages" / "discover.json"
    record.write_text(content)
    assert main(["discover", f"run_dir={run_dir}", *tiny]) == CONFIG_ERROR
    _refused(capsys, str(record))
    assert record.read_text() == content


def test_a_run_directory_is_bound_to_its_env(run_dir, capsys, tiny):
    assert main(["learn", f"run_dir={run_dir}", *tiny, "env=diffdrive_maze"]) == CONFIG_ERROR
    _refused(capsys, str(run_dir), "map dots", "map maze")
    assert not (run_dir / "stages" / "learn.json").exists()


def test_a_run_directory_is_bound_to_its_map_file(tmp_path, capsys, tiny, open_room_map):
    run_dir = tmp_path / "run"
    args = ["run", f"run_dir={run_dir}", "run_stages=[explore]", f"env.map={open_room_map}"]
    assert main([*args, *tiny]) == 0
    capsys.readouterr()
    other = tmp_path / "other.png"
    shutil.copy(open_room_map, other)
    assert main([*args[:3], f"env.map={other}", *tiny]) == 0  # the same image elsewhere
    capsys.readouterr()
    assert main([*args[:3], "env.map=dots", *tiny]) == CONFIG_ERROR
    _refused(capsys, "an image file", "map dots")
    record = json.loads((run_dir / "stages" / "explore.json").read_text())
    assert record["env"]["map"]["image_sha256"]
