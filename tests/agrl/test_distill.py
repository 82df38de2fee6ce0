import shutil

import pytest
import torch
from tensordict.nn import TensorDictModule

from agrl.artifacts import read_csv
from agrl.distill import WaypointTeacher
from agrl.evaluate import make_goal_env, make_planner
from agrl.her import GoalRelabeler
from agrl.learn import run_learn
from agrl.modules import CellArchive, load_goal_model
from agrl.modules.actor_critic import PRE_TANH_KEY


def _aim():
    """An actor whose output is the robot-frame goal it is given: it shows what it aims at."""
    return TensorDictModule(
        lambda obs: obs[..., -2:], in_keys=["observation"], out_keys=[PRE_TANH_KEY]
    )


def _teacher(room_run, cfg, num_envs=16):
    env = make_goal_env(cfg, load_goal_model(room_run / "goal_model.pt"), num_envs, seed=0)
    planner = make_planner(cfg.env.waypoints, CellArchive.load(room_run / "archive").goals)
    relabeler = GoalRelabeler(env)
    return env, WaypointTeacher(relabeler, planner), planner, relabeler


def test_the_teacher_aims_at_the_next_waypoint_and_leaves_the_batch_alone(
    room_run, open_room, compose_config
):
    cfg = compose_config(*open_room, "env.waypoints.spacing=20")
    env, teacher, planner, relabeler = _teacher(room_run, cfg)
    batch = env.rollout(5, break_when_any_done=False).reshape(-1)
    before = batch.clone()
    teacher.freeze(_aim())
    actions = teacher(batch)

    assert (batch == before).all()
    waypoints = planner.next_waypoints(batch["achieved_goal"], batch["goal_state"])
    aimed = batch.exclude("next").clone()
    relabeler.write_goal(aimed, waypoints, prefixes=((),))
    torch.testing.assert_close(actions, aimed["observation"][:, -2:])
    # some goals of the room lie beyond the first waypoint: the teacher aims short of them
    assert not torch.allclose(actions, batch["observation"][:, -2:])


def test_the_teacher_needs_a_frozen_actor_and_restores_it(room_run, open_room, compose_config):
    cfg = compose_config(*open_room)
    env, teacher, _, _ = _teacher(room_run, cfg)
    batch = env.reset()
    with pytest.raises(RuntimeError, match="call freeze"):
        teacher(batch)
    assert teacher.state_dict() == {}
    actor = torch.nn.Linear(2, 2)
    module = TensorDictModule(actor, in_keys=["policy_goal"], out_keys=[PRE_TANH_KEY])
    teacher.freeze(module)
    frozen = teacher(batch)
    with torch.no_grad():
        actor.weight.add_(1.0)  # the learner moves on; the teacher does not
    torch.testing.assert_close(teacher(batch), frozen)
    restored = WaypointTeacher(teacher.relabeler, teacher.planner)
    restored.load_state_dict(teacher.state_dict(), module)
    torch.testing.assert_close(restored(batch), frozen)


def test_learning_with_the_teacher_logs_its_error_from_imitation_start(
    room_run, open_room, compose_config, tmp_path
):
    run_dir = tmp_path / "run"
    shutil.copytree(room_run, run_dir)
    cfg = compose_config(
        *open_room,
        "learn.imitation_weight=1.0",
        "learn.imitation_start=2880",
        "learn.env_steps=3840",
        "learn.eval_every=960",
        "learn.updates_per_step=0.05",
    )
    run_learn(cfg, run_dir)
    rows = read_csv(run_dir / "metrics.csv")
    imitation = [row["train/loss_imitation"] for row in rows]
    assert imitation[:2] == ["", ""] and all(float(e) >= 0 for e in imitation[2:])


def test_imitation_needs_the_envs_waypoint_settings(room_run, open_room, compose_config, tmp_path):
    run_dir = tmp_path / "run"
    shutil.copytree(room_run, run_dir)
    cfg = compose_config(*open_room, "learn.imitation_weight=1.0", "~env.waypoints")
    with pytest.raises(ValueError, match="imitation_weight=1.0 plans with the env's waypoint"):
        run_learn(cfg, run_dir)
