import json
import shutil

import pytest
import torch
from torchrl.envs.utils import step_mdp

from agrl.artifacts import read_csv
from agrl.distill import (
    PRE_TANH_KEY,
    TEACHER_KEY,
    DAggerPolicy,
    make_student,
    run_distill,
)
from agrl.factories import POLICY_GOAL, make_goal_env, make_planner
from agrl.learn import run_learn
from agrl.modules import (
    CellArchive,
    GoalRelabeler,
    WaypointFollower,
    WaypointTeacher,
    load_goal_model,
    make_td3_actor_critic,
)

DISTILL = [
    "distill.iterations=3",
    "distill.num_envs=32",
    "distill.steps_per_iteration=150",
    "distill.batch_size=256",
    "distill.hidden=[64,64]",
]


@pytest.fixture(scope="module")
def learned_room(room_run, open_room, compose_config, tmp_path_factory):
    """The open room's run after a short learning stage (its actor.pt is the teacher's)."""
    run_dir = tmp_path_factory.mktemp("learned") / "run"
    shutil.copytree(room_run, run_dir)
    budget = ["learn.env_steps=1920", "learn.updates_per_step=0.1", "learn.eval_every=1920"]
    run_learn(compose_config(*open_room, *budget), run_dir)
    return run_dir


def _env_and_teacher(cfg, run_dir):
    goal_model = load_goal_model(run_dir / "goal_model.pt")
    env = make_goal_env(cfg, goal_model, 8, env_seed=0, goal_seed=1)
    observation_dim = env.observation_spec["observation"].shape[-1]
    actor, _ = make_td3_actor_critic(
        observation_dim, goal_model.code_dim, env.action_spec, goal_key=POLICY_GOAL
    )
    actor.load_state_dict(torch.load(run_dir / "actor.pt", weights_only=True))
    planner = make_planner(cfg.env.waypoints, CellArchive.load(run_dir / "archive").goals)
    return env, actor, WaypointTeacher(actor, GoalRelabeler(env), planner), planner


def _label_matches_the_actor_at(env, actor, td, label, waypoints):
    inputs = td.clone()
    GoalRelabeler(env).write_goal(inputs, waypoints, prefixes=((),))
    with torch.no_grad():
        assert torch.allclose(label.tanh(), actor(inputs)["action"], atol=1e-6)
    assert not torch.equal(inputs["observation"], td["observation"])


def test_the_teacher_is_the_actor_aimed_at_the_next_waypoint(
    learned_room, open_room, compose_config
):
    cfg = compose_config(*open_room)
    env, actor, teacher, planner = _env_and_teacher(cfg, learned_room)
    td = env.reset()
    before = td.clone()
    label = teacher(td)
    assert (td == before).all()  # the teacher works on a copy
    waypoints = planner.next_waypoints(td["achieved_goal"], td["goal_state"])
    _label_matches_the_actor_at(env, actor, td, label, waypoints)
    with pytest.raises(ValueError, match="ending with nn.Tanh"):
        WaypointTeacher(make_student(4, 2, env.action_spec), GoalRelabeler(env), planner)


def test_the_tracking_teacher_aims_at_the_current_waypoint_of_its_plan(
    learned_room, open_room, compose_config
):
    cfg = compose_config(*open_room)
    env, actor, _, planner = _env_and_teacher(cfg, learned_room)
    tracker = WaypointFollower(reach_radius=15.0, planner=planner, replan_distance=40.0)
    teacher = WaypointTeacher(actor, GoalRelabeler(env), planner, tracker)
    td = env.reset()
    label = teacher(td)  # the first step of the episode: a plan from the start
    plans = planner.plan(td["achieved_goal"], td["goal_state"])
    assert torch.allclose(tracker.waypoints[:, : plans.shape[1]], plans)
    _label_matches_the_actor_at(env, actor, td, label, plans[:, 0])
    td = step_mdp(env.step(td.set("action", label.tanh())))
    assert (td["step_count"] == 1).all()
    label = teacher(td)  # not planned again: the same paths
    assert torch.allclose(tracker.waypoints[:, : plans.shape[1]], plans)
    current = tracker.current()
    _label_matches_the_actor_at(env, actor, td, label, current)


def test_dagger_acts_as_the_teacher_with_probability_beta(learned_room, open_room, compose_config):
    cfg = compose_config(*open_room)
    env, _, teacher, _ = _env_and_teacher(cfg, learned_room)
    observation_dim = env.observation_spec["observation"].shape[-1]
    student = make_student(observation_dim, 2, env.action_spec, hidden=(16,))
    policy = DAggerPolicy(student, teacher, torch.Generator().manual_seed(0))
    td = env.reset()
    policy.beta = 1.0
    acted = policy(td.clone())
    assert torch.allclose(acted["action"], acted[TEACHER_KEY].tanh())
    policy.beta = 0.0
    acted = policy(td.clone())
    with torch.no_grad():
        assert torch.allclose(acted["action"], student(td.clone())["action"])
        assert not torch.allclose(acted[PRE_TANH_KEY], acted[TEACHER_KEY])


@pytest.mark.parametrize(("start", "teacher"), [("fixed", "replan"), ("archive", "track")])
def test_distillation_fits_the_teacher_and_writes_its_outputs(
    learned_room, open_room, compose_config, tmp_path, start, teacher
):
    run_dir = tmp_path / "run"
    shutil.copytree(learned_room, run_dir)
    overrides = (*DISTILL, f"distill.start={start}", f"distill.teacher={teacher}")
    result = run_distill(compose_config(*open_room, *overrides), run_dir)
    rows = read_csv(run_dir / "distill.csv")
    assert [int(r["iteration"]) for r in rows] == [0, 1, 2]
    assert [float(r["beta"]) for r in rows] == [1.0, 0.5, 0.25]
    assert int(rows[-1]["labels"]) == result.labels == 3 * 32 * 30
    summary = json.loads((run_dir / "distill.json").read_text())
    assert summary["student"]["success"] == result.success == float(rows[-1]["eval/success"])
    assert summary["teacher"]["n_targets"] == 64
    # the student regresses the teacher: its error on the labels falls well below a fresh one's
    cfg = compose_config(*open_room, *DISTILL)
    env, _, teacher, _ = _env_and_teacher(cfg, run_dir)
    fresh = make_student(
        env.observation_spec["observation"].shape[-1], 2, env.action_spec, (64, 64)
    )
    trained = make_student(
        env.observation_spec["observation"].shape[-1], 2, env.action_spec, (64, 64)
    )
    trained.load_state_dict(torch.load(run_dir / "student.pt", weights_only=True))
    td = env.reset()
    target = teacher(td).clamp(-3, 3)
    with torch.no_grad():
        errors = [(s(td.clone())[PRE_TANH_KEY] - target).pow(2).mean() for s in (fresh, trained)]
    assert errors[1] < 0.5 * errors[0]
    for figure in ("distill_curve.png", "trajectories_distilled.png"):
        assert (run_dir / figure).stat().st_size > 10_000


def test_distillation_needs_the_learned_actor_and_waypoints(
    room_run, learned_room, open_room, compose_config
):
    with pytest.raises(ValueError, match=r"actor.pt is missing: agrl distill needs"):
        run_distill(compose_config(*open_room, *DISTILL), room_run)
    no_waypoints = compose_config(*open_room, *DISTILL, "env.waypoints.enabled=false")
    with pytest.raises(ValueError, match="none enabled"):
        run_distill(no_waypoints, learned_room)
