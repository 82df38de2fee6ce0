import pytest
import torch
from tensordict.nn import TensorDictModule
from torchrl.envs import InitTracker

from agrl.conf.schema import rule_errors
from agrl.factories import make_goal_env, make_planner
from agrl.learn import run_learn
from agrl.modules import CellArchive, GoalRelabeler, GuidedCollectionPolicy, load_goal_model


def _guided_env(room_run, cfg, fraction, num_envs=16):
    model = load_goal_model(room_run / "goal_model.pt")
    env = make_goal_env(cfg, model, num_envs, env_seed=0, goal_seed=1)
    env.append_transform(InitTracker())
    # The action is the robot-frame goal the policy is given: it shows what it aimed at.
    aim = TensorDictModule(lambda obs: obs[..., -2:], in_keys=["observation"], out_keys=["action"])
    archive = CellArchive.load(room_run / "archive")
    planner = make_planner(cfg.env.waypoints, archive.goals)
    relabeler = GoalRelabeler(env)
    guide = GuidedCollectionPolicy(aim, relabeler, planner, 15.0, fraction, seed=0)
    return env, guide, planner, relabeler


def test_guided_episodes_aim_at_waypoints_and_keep_their_own_goal(
    room_run, open_room, compose_config
):
    cfg = compose_config(*open_room, "env.waypoints.spacing=20")
    env, guide, planner, relabeler = _guided_env(room_run, cfg, fraction=0.5)
    td = env.reset()
    own_goal = td.select("goal", "goal_state", "observation").clone()
    guide(td)
    waypoints = planner.plan(td["achieved_goal"], td["goal_state"])
    assert torch.equal(guide.waypoints, waypoints)
    assert 0 < int(guide.guided.sum()) < 16
    # the stored inputs stay those of the episode's goal ...
    assert (td.select(*own_goal.keys()) == own_goal).all()
    # ... the unguided robots aim at it, the guided ones at their first waypoint not yet
    # reached (a start within reach_radius of the first one aims at the next)
    current = waypoints[torch.arange(len(waypoints)), guide.follower.index]
    assert torch.equal(guide.follower.current(), current)
    unguided = ~guide.guided
    assert torch.equal(td["action"][unguided], own_goal["observation"][unguided, -2:])
    guided = guide.guided
    aimed = td[guided].clone()
    relabeler.write_goal(aimed, current[guided], prefixes=((),))
    assert torch.allclose(td["action"][guided], aimed["observation"][:, -2:])
    assert not torch.allclose(td["action"][guided], own_goal["observation"][guided, -2:])


def test_guided_robots_move_on_to_the_next_waypoint_on_arrival(room_run, open_room, compose_config):
    cfg = compose_config(*open_room, "env.waypoints.spacing=20")
    env, guide, planner, _ = _guided_env(room_run, cfg, fraction=1.0, num_envs=4)
    td = env.reset()
    guide(td)
    assert guide.guided.all()
    index = guide.follower.index.clone()
    td["achieved_goal"] = guide.follower.current().clone()  # as if each robot were on it
    td["is_init"] = torch.zeros_like(td["is_init"])
    guide(td)
    assert torch.equal(guide.follower.index, (index + 1).clamp(max=guide.waypoints.shape[1] - 1))


def test_the_draw_of_guided_episodes_is_seeded(room_run, open_room, compose_config):
    cfg = compose_config(*open_room)
    draws = []
    for _ in range(2):
        env, guide, _, _ = _guided_env(room_run, cfg, fraction=0.5, num_envs=64)
        guide(env.reset())
        draws.append(guide.guided.clone())
    assert torch.equal(*draws)
    state = guide.rng_state()
    guide(env.reset())
    again = guide.guided.clone()
    guide.set_rng_state(state)
    guide(env.reset())
    assert torch.equal(guide.guided, again)


def test_learning_with_guided_episodes_runs(room_run, open_room, compose_config, tmp_path):
    import shutil

    run_dir = tmp_path / "run"
    shutil.copytree(room_run, run_dir)
    cfg = compose_config(
        *open_room,
        "learn.guide={fraction:0.5}",
        "learn.env_steps=2880",
        "learn.eval_every=2880",
        "learn.updates_per_step=0.05",
    )
    assert run_learn(cfg, run_dir).env_steps == 2880


@pytest.mark.parametrize("fraction", [-0.1, 1.5])
def test_a_guide_fraction_outside_0_1_is_refused(room_run, open_room, compose_config, fraction):
    cfg = compose_config(*open_room)
    with pytest.raises(ValueError, match="fraction must be in"):
        _guided_env(room_run, cfg, fraction=fraction)


def test_guiding_needs_the_envs_waypoint_settings(open_room, compose_config):
    from omegaconf import OmegaConf

    # The diffdrive schema always has env.waypoints: an env config without them, as a plain
    # config (an env of the user's own) can be.
    values = OmegaConf.to_container(compose_config(*open_room, "learn.guide={fraction:0.5}"))
    del values["env"]["waypoints"]
    assert rule_errors(values) == [
        "learn.guide uses the archive graph of the env's waypoint settings, but env=diffdrive "
        "has no env.waypoints"
    ]
