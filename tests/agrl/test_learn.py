import dataclasses
import json
import shutil

import pytest
import torch
from tensordict.nn import TensorDictModule

from agrl.artifacts import read_csv
from agrl.conf.schema import config_errors
from agrl.evaluate import Evaluator
from agrl.learn import run_learn
from agrl.modules import CellArchive, load_goal_model


def _copy(run_dir, tmp_path):
    target = tmp_path / "run"
    shutil.copytree(run_dir, target)
    return target


def test_td3_learns_to_reach_goals_in_an_open_room(room_run, open_room, compose_config, tmp_path):
    run_dir = _copy(room_run, tmp_path)
    cfg = compose_config(
        *open_room,
        "learn.env_steps=17280",
        "learn.updates_per_step=0.5",
        "learn.eval_every=8640",
        "env.waypoints.enabled=true",
    )
    result = run_learn(cfg, run_dir)
    archive = CellArchive.load(run_dir / "archive").goals
    evaluator = Evaluator(cfg, load_goal_model(run_dir / "goal_model.pt"), archive)

    def random_actions():
        return torch.rand(len(evaluator.targets), 2) * 2 - 1

    random_policy = TensorDictModule(random_actions, in_keys=[], out_keys=["action"])
    baseline, _ = evaluator(random_policy, 0)
    assert result.success >= max(3 * baseline.success, baseline.success + 0.15)
    assert result.final_distance_median < 0.7 * baseline.final_distance_median
    rows = read_csv(run_dir / "metrics.csv")
    assert [int(r["env_steps"]) for r in rows] == [8640, 17280]
    summary = json.loads((run_dir / "eval.json").read_text())
    assert summary["n_targets"] == summary["waypoints"]["n_targets"] == 64
    assert summary["target_reconstruction"] == dataclasses.asdict(evaluator.reconstruction)
    # following waypoints planned through the archive also beats chance (straight lines here)
    assert float(rows[-1]["eval_waypoints/success"]) == summary["waypoints"]["success"]
    assert summary["waypoints"]["success"] >= baseline.success + 0.15
    for figure in ("learning_curve.png", "trajectories.png", "trajectories_waypoints.png"):
        assert (run_dir / figure).stat().st_size > 10_000


GUIDED = ["learn.guide={fraction:0.5}", "learn.warmup_frames=960"]  # guided before the checkpoint


@pytest.mark.parametrize("guided", [[], GUIDED], ids=["plain", "guided"])
def test_resume_after_an_interruption_reproduces_the_uninterrupted_run(
    room_run, open_room, compose_config, tmp_path, kill_after_first_checkpoint, guided
):
    budget = [
        *open_room,
        *guided,
        "learn.env_steps=3840",
        "learn.updates_per_step=0.1",
        "learn.eval_every=960",
        "learn.checkpoint_every=1920",
        "learn.buffer_size=10000",
    ]
    straight = _copy(room_run, tmp_path / "a")
    run_learn(compose_config(*budget), straight)

    interrupted = _copy(room_run, tmp_path / "b")
    revive = kill_after_first_checkpoint()  # killed right after the first checkpoint
    with pytest.raises(KeyboardInterrupt):
        run_learn(compose_config(*budget), interrupted)
    revive()
    run_learn(compose_config(*budget, "resume=true"), interrupted)

    rows_a = read_csv(straight / "metrics.csv")
    deterministic = [k for k in rows_a[0] if k not in ("seconds", "charts/SPS")]
    rows_b = read_csv(interrupted / "metrics.csv")
    assert len(rows_a) == len(rows_b) == 4
    assert [[r[k] for k in deterministic] for r in rows_a] == [
        [r[k] for k in deterministic] for r in rows_b
    ]


def test_evaluation_targets_are_fixed_held_out_valid_states(room_run, open_room, compose_config):
    cfg = compose_config(*open_room)
    goal_model = load_goal_model(room_run / "goal_model.pt")
    archive = CellArchive.load(room_run / "archive").goals
    first, second = Evaluator(cfg, goal_model, archive), Evaluator(cfg, goal_model, archive)
    assert torch.equal(first.targets, second.targets)
    assert first.base_env.is_valid_goal(first.targets).all()
    assert not (first.targets[:, None] == archive[None]).all(-1).any()
    assert torch.allclose(first.codes, goal_model.encode(first.targets))
    # the waypoint evaluation runs on the same targets; the planner, like the policy, knows
    # each target only through its code: every plan ends at the code's decoded mean
    decoded, _ = goal_model.decode(first.codes)
    assert torch.allclose(first.waypoints[:, -1], decoded)
    assert not torch.allclose(first.waypoints[:, -1], first.targets)
    with pytest.raises(ValueError, match="needs the exploration archive"):
        Evaluator(cfg, goal_model)
    plain = Evaluator(compose_config(*open_room, "env.waypoints.enabled=false"), goal_model)
    assert plain.waypoints is None and plain.waypoint_env is None


def test_evaluation_gives_the_policy_only_the_targets_code(room_run, open_room, compose_config):
    cfg = compose_config(*open_room, "env.waypoints.enabled=false")
    goal_model = load_goal_model(room_run / "goal_model.pt")
    evaluator = Evaluator(cfg, goal_model)
    seen = []

    def still(goal_state):
        seen.append(goal_state.clone())
        return torch.zeros(len(goal_state), 2)

    evaluator(TensorDictModule(still, in_keys=["goal_state"], out_keys=["action"]), 0)
    with torch.no_grad():
        decoded = goal_model.decode(evaluator.codes)[0]
    # the goal-derived inputs (the robot-frame goal) come from the decoded code, as in training
    assert torch.allclose(seen[0], decoded) and not torch.allclose(seen[0], evaluator.targets)
    error = (decoded - evaluator.targets).norm(dim=-1)
    within = float((error <= evaluator.threshold).float().mean())
    assert evaluator.reconstruction.success == pytest.approx(within)
    assert evaluator.reconstruction.distance_median == pytest.approx(float(error.median()))


def test_her_relabelling_rederives_every_goal_input(room_run, open_room, compose_config):
    from torchrl.data import HERReplayBuffer, LazyTensorStorage

    from agrl.factories import make_goal_env
    from agrl.modules.learn.her import GoalRelabeler

    cfg = compose_config(*open_room)
    env = make_goal_env(
        cfg, load_goal_model(room_run / "goal_model.pt"), 4, env_seed=0, goal_seed=1
    )
    relabel = GoalRelabeler(env)
    buffer = HERReplayBuffer(
        relabel,
        her_ratio=1.0,
        goal_key="goal_state",
        achieved_goal_key=("next", "achieved_goal"),
        storage=LazyTensorStorage(1000),
        batch_size=64,
    )
    episodes = env.rollout(30, break_when_any_done=False).reshape(-1)
    # The relabeller's declared keys, with the episode ends and the reward HER reads and
    # rewrites, are all it needs stored.
    her_keys = [("next", "done"), ("next", "terminated"), ("next", "reward")]
    buffer.extend(episodes.select(*relabel.keys, *her_keys))
    batch = buffer.sample()
    model = relabel.goal.goal_model
    decoded, _ = model.decode(batch["goal"])
    assert torch.allclose(batch["goal_state"], decoded, atol=1e-4)
    assert torch.equal(batch["goal"], batch["next", "goal"])
    expected = relabel.goal.compute_reward(batch["next", "achieved_goal"], batch["goal"])
    assert torch.allclose(batch["next", "reward"], expected)
    frame = relabel.robot_frame.relative_goal(batch["state"], batch["goal_state"])
    assert torch.allclose(batch["observation"][:, -2:], frame, atol=1e-6)


def test_learning_with_her_runs_and_checkpoints(room_run, open_room, compose_config, tmp_path):
    run_dir = _copy(room_run, tmp_path)
    cfg = compose_config(
        *open_room,
        "learn.her={}",
        "learn.env_steps=2880",
        "learn.updates_per_step=0.05",
        "learn.eval_every=2880",
        "learn.checkpoint_every=1920",
        "learn.buffer_size=10000",
    )
    result = run_learn(cfg, run_dir)
    assert result.env_steps == 2880 and (run_dir / "checkpoints" / "last" / "state.pt").is_file()
    storage = run_dir / "checkpoints" / "last" / "replay_buffer" / "storage"
    stored = {str(p.relative_to(storage).with_suffix("")) for p in storage.rglob("*.memmap")}
    assert {"observation", "action", "policy_goal", "goal_state", "next/reward"} <= stored
    # Only what TD3 and the relabelling read is kept of the collected transitions.
    assert not stored & {"truncated", "step_count", "next/truncated", "collector/traj_ids"}


def test_her_with_a_buffer_that_would_wrap_is_refused(open_room, compose_config):
    cfg = compose_config(*open_room, "learn.her={}", "learn.buffer_size=1000")
    (error,) = config_errors(cfg)
    assert "learn.her needs learn.buffer_size >= learn.env_steps (1000 < 400000)" in error


def test_the_robot_frame_goal_is_scaled_by_the_env_config(room_run, open_room, compose_config):
    from agrl.factories import make_goal_env
    from agrl.modules import RobotFrameGoal

    cfg = compose_config(*open_room, "env.robot_frame_scale=100")
    env = make_goal_env(
        cfg, load_goal_model(room_run / "goal_model.pt"), 4, env_seed=0, goal_seed=1
    )
    td = env.reset()
    offset = (td["goal_state"] - td["state"][:, :2]).norm(dim=-1)
    assert torch.allclose(td["observation"][:, -2:].norm(dim=-1), offset / 100.0, atol=1e-5)
    assert [t.scale for t in env.transform if isinstance(t, RobotFrameGoal)] == [100.0]


def test_the_arm_gets_its_joint_space_error_as_the_relative_goal(compose_config):
    from agrl.factories import make_goal_env
    from agrl.modules import GaussianVAE

    cfg = compose_config("env=arm_capsule")  # on by default, divided by 0.5 rad
    goal_model = GaussianVAE(goal_dim=7, latent_dim=1)
    goal_model.fit_statistics(torch.rand(100, 7))
    td = make_goal_env(cfg, goal_model, 2, env_seed=0, goal_seed=1).reset()
    offset = (td["goal_state"] - td["achieved_goal"]) / 0.5
    assert torch.allclose(td["observation"][:, 7:], offset, atol=1e-5)


def test_archive_starts_skip_the_poses_an_obstacle_blind_exploration_archived(
    open_room, compose_config, tmp_path
):
    from agrl.discover import run_discover
    from agrl.explore import run_explore
    from agrl.factories import make_env

    # AGRL-'s uniform states cover the whole 600 x 600 box; the room is 120 x 120 of it
    cfg = compose_config(
        *(override for override in open_room if not override.startswith("explore.")),
        "explore=uniform",
        "explore.num_states=400",
        "learn.env_steps=640",
        "learn.warmup_frames=640",
        "learn.eval_every=640",
        "learn.eval_targets=8",
        "env.waypoints.enabled=false",
    )
    run_dir = tmp_path / "run"
    run_explore(cfg, run_dir)
    run_discover(cfg, run_dir)
    blind = _copy(run_dir, tmp_path / "blind")
    archive = CellArchive.load(run_dir / "archive")
    states = archive.env_states["state"]
    valid = make_env(cfg.env, 1).is_valid_state(states)
    assert 0 < int(valid.sum()) < len(states)
    with pytest.warns(UserWarning, match=f"{int((~valid).sum())} of the archive's {len(states)}"):
        run_learn(cfg, run_dir)
    # with no pose the robot can be in, a clear error
    archive.env_states["state"][:, :2] = 50.0  # in the wall around the room
    archive.save(blind / "archive")
    with pytest.raises(ValueError, match="none of the archive's 400 states is a valid start"):
        run_learn(cfg, blind)


@pytest.mark.parametrize("fraction", [0.0, 0.25])
def test_a_share_of_archive_starts_is_the_start_pose(room_run, open_room, compose_config, fraction):
    from agrl import learn

    cfg = compose_config(
        *open_room, "learn.start=archive", f"learn.fixed_start_fraction={fraction}"
    )
    archive = CellArchive.load(room_run / "archive")
    env = learn.make_train_env(cfg, load_goal_model(room_run / "goal_model.pt"), archive)
    start = torch.tensor(cfg.env.start)
    at_start = torch.stack(
        [(env.reset()["state"] == start).all(-1).float().mean() for _ in range(200)]
    )
    pooled = env.base_env._start_pool
    assert len(pooled) == round(len(archive.env_states["state"]) / (1 - fraction))
    assert abs(at_start.mean().item() - fraction) < 0.03


def test_noiseless_robots_run_as_evaluation_does(
    room_run, open_room, compose_config, tmp_path, monkeypatch
):
    from agrl import learn

    agents, checked = [], []
    make_agent = learn.make_agent
    monkeypatch.setattr(
        learn.loop, "make_agent", lambda *a: agents.append(make_agent(*a)) or agents[0]
    )

    class Recording(learn.factories.Collector):
        def __iter__(self):
            for batch in super().__iter__():
                actor = agents[0].actor
                with torch.no_grad():
                    bare = actor(batch.select(*actor.in_keys).clone())["action"]
                checked.append((batch["state"][:, 0], bare, batch["action"]))
                yield batch

    monkeypatch.setattr(learn.factories, "Collector", Recording)
    cfg = compose_config(
        *open_room,
        "learn.start=archive",
        "learn.noiseless={fraction:0.25}",
        "learn.warmup_frames=0",
        "learn.env_steps=1920",
    )
    k = learn.factories.noiseless_robots(cfg)
    assert k == cfg.learn.num_envs // 4
    learn.run_learn(cfg, _copy(room_run, tmp_path))
    start = torch.tensor(cfg.env.start, dtype=torch.float32)
    assert len(checked) == 2
    for first_states, bare, taken in checked:
        assert (first_states[:k] == start).all()
        assert not (first_states[k:] == start).all()
        assert torch.allclose(taken[:k], bare[:k], atol=1e-5)
        assert (taken[k:] - bare[k:]).abs().mean() > 0.05  # exploration noise


def test_the_greedy_term_on_the_noiseless_robots_latest_states(
    room_run, open_room, compose_config, tmp_path, monkeypatch
):
    from agrl import learn

    pools, batches = [], []
    make_visited_states = learn.make_visited_states
    monkeypatch.setattr(
        learn.loop,
        "make_visited_states",
        lambda cfg: pools.append(make_visited_states(cfg)) or pools[0],
    )

    class Recording(learn.factories.Collector):
        def __iter__(self):
            for batch in super().__iter__():
                batches.append(batch.clone())
                yield batch

    monkeypatch.setattr(learn.factories, "Collector", Recording)
    settings = [
        *open_room,
        "learn.start=archive",
        "learn.noiseless={fraction:0.25}",
        "learn.warmup_frames=0",
        "learn.env_steps=1920",
        "learn.checkpoint_every=1920",
    ]
    plain = _copy(room_run, tmp_path / "plain")
    learn.run_learn(compose_config(*settings), plain)
    visited = ["learn.greedy={weight:0,noiseless:{weight:10,states:400}}"]
    cfg = compose_config(*settings, *visited)
    run_dir = _copy(room_run, tmp_path / "visited")
    learn.run_learn(cfg, run_dir)
    # the pool holds the latest transitions of the robots without noise, and none other
    (pool,) = pools
    k = learn.factories.noiseless_robots(cfg)
    last, before = (b[:k].reshape(-1)["state"] for b in batches[-1:-3:-1])
    assert len(pool) == 400 and len(last) == k * cfg.env.max_steps == 240
    kept = pool.storage[:400]["state"]

    def nearest(states, among):
        exact = "donot_use_mm_for_euclid_dist"
        return torch.cdist(states, among, compute_mode=exact).min(1).values

    assert nearest(last, kept).max() == 0  # all of the last batch's
    assert nearest(kept, torch.cat((last, before[-160:]))).max() == 0
    assert nearest(kept, batches[-1][k:].reshape(-1)["state"]).min() > 0
    trained, plain_trained = torch.load(run_dir / "actor.pt"), torch.load(plain / "actor.pt")
    assert not all(torch.equal(trained[k], plain_trained[k]) for k in trained)
    state = torch.load(run_dir / "checkpoints" / "last" / "state.pt", weights_only=False)
    assert "visited_states" in state

    cfg.learn.greedy.noiseless.states = 100
    assert config_errors(cfg) == [
        "learn.greedy.noiseless.states=100 is less than the 240 transitions the robots without "
        "noise make per batch"
    ]
    cfg.learn.noiseless = None
    (error,) = config_errors(cfg)
    assert error.endswith(
        "acts on the states of the robots without noise: it needs learn.noiseless"
    )


@pytest.mark.parametrize("goals", ["prior", "posterior"])
def test_training_goals_from_the_prior_or_the_posterior(
    room_run, open_room, compose_config, tmp_path, monkeypatch, goals
):
    from agrl import learn
    from agrl.artifacts import read_csv
    from agrl.modules import GoalTransform

    sampled = []
    original = GoalTransform.sample_goals

    def sample_goals(self, n):
        codes = original(self, n)
        sampled.append((self.sampling, codes))
        return codes

    monkeypatch.setattr(GoalTransform, "sample_goals", sample_goals)
    run_dir = _copy(room_run, tmp_path)
    cfg = compose_config(*open_room, "learn.env_steps=1920", f"learn.goals={goals}")
    learn.run_learn(cfg, run_dir)
    assert sampled and {sampling for sampling, _ in sampled} == {goals}
    rows = read_csv(run_dir / "metrics.csv")
    assert 0.0 <= float(rows[-1]["train/goal_valid"]) <= 1.0
    if goals == "posterior":  # codes of archive states: every decoded goal lies in the room
        assert float(rows[-1]["train/goal_valid"]) > 0.9


def test_the_exp_reward_anneals_and_sampled_rewards_follow(
    room_run, open_room, compose_config, tmp_path
):
    from agrl import learn
    from agrl.artifacts import read_csv
    from agrl.factories import make_stage_goal_env

    # 32 robots x 30 steps: each batch is 32 episodes; halve sigma2 every 32 episodes.
    overrides = ["reward=exp", "learn.sigma2_decay={factor:0.5,episodes:32}"]
    cfg = compose_config(*open_room, *overrides, "learn.env_steps=3840", "learn.eval_every=960")
    env = make_stage_goal_env(cfg, load_goal_model(room_run / "goal_model.pt"), 4, "learn")
    temperature = learn.make_sampled_rewards(cfg, env)
    assert [temperature.sigma2(f) for f in (0, 959, 960, 1920, 2880)] == [100, 100, 50, 25, 12.5]
    td = env.rollout(3)
    temperature.update(1920)
    fresh = temperature.fresh(td.clone())
    distance = (td["next", "achieved_goal"] - td["goal_state"]).norm(dim=-1, keepdim=True)
    assert torch.allclose(fresh["next", "reward"], torch.exp(-distance / 25.0), atol=1e-5)
    assert torch.allclose(td["next", "reward"], torch.exp(-distance / 100.0), atol=1e-5)

    run_dir = _copy(room_run, tmp_path)
    learn.run_learn(cfg, run_dir)
    rows = read_csv(run_dir / "metrics.csv")
    assert [float(r["train/reward_sigma2"]) for r in rows] == [100.0, 50.0, 25.0, 12.5]


@pytest.mark.parametrize(
    ("mode", "heuristic_lambda", "critic_geodesic"),
    [("shaping", 1.0, False), ("reward", 1.0, False), ("shaping", 0.5, False)]
    + [("shaping", 1.0, True), ("reward", 1.0, True)],
    ids=["shaping", "reward", "shaping-short-horizon", "shaping-read", "reward-read"],
)
def test_geodesic_rewards_are_what_the_updates_learn_from(
    room_run,
    open_room,
    compose_config,
    tmp_path,
    monkeypatch,
    mode,
    heuristic_lambda,
    critic_geodesic,
):
    from agrl.factories import make_planner
    from agrl.modules import TD3Update

    keys = ["achieved_goal", "goal_state", ("next", "achieved_goal"), ("next", "reward")]
    sampled, discounts = [], set()
    update = TD3Update.__call__

    def recording_update(self, batch, visited=None):
        sampled.append(batch.select(*keys, strict=False).clone())
        discounts.add(round(float(self.loss.value_estimator.gamma), 6))
        return update(self, batch, visited)

    monkeypatch.setattr(TD3Update, "__call__", recording_update)
    run_dir = _copy(room_run, tmp_path)
    horizon = "null" if heuristic_lambda == 1 else heuristic_lambda
    settings = ["reward=distance", f"learn.geodesic={{mode:{mode},scale:50}}"]
    settings += [f"learn.geodesic.heuristic_lambda={horizon}"]
    settings += [f"learn.critic_geodesic={critic_geodesic}"]  # then read from its features
    cfg = compose_config(*open_room, *settings, "learn.env_steps=2880", "learn.gamma=0.9")
    run_learn(cfg, run_dir)
    assert sampled
    # the TD target discounts by lambda * gamma; the shaping below keeps gamma
    assert discounts == {round(0.9 * heuristic_lambda, 6)}
    batch = sampled[-1]
    planner = make_planner(cfg.env.waypoints, CellArchive.load(run_dir / "archive").goals)
    goal = batch["goal_state"]
    after = -planner.distances(batch["next", "achieved_goal"], goal)[:, None] / 50
    if mode == "reward":
        expected = after
    else:  # the env's reward (relabelled by HER) plus the shaping
        before = -planner.distances(batch["achieved_goal"], goal)[:, None] / 50
        distance = (batch["next", "achieved_goal"] - goal).norm(dim=-1, keepdim=True)
        expected = -distance + 0.9 * after - before
    assert torch.allclose(batch["next", "reward"], expected, atol=1e-4)


def test_the_critic_learns_from_the_geodesic_features_and_the_actor_acts_without_them(
    room_run, open_room, compose_config, tmp_path, monkeypatch
):
    from agrl.factories import make_planner
    from agrl.modules import TD3Update

    sampled, visited_states = [], []
    update = TD3Update.__call__

    def recording_update(self, batch, visited=None):
        sampled.append(batch.clone())
        return update(self, batch, lambda: visited_states.append(visited()) or visited_states[-1])

    monkeypatch.setattr(TD3Update, "__call__", recording_update)
    run_dir = _copy(room_run, tmp_path)
    noiseless = ["learn.start=archive", "learn.noiseless={fraction:0.25}", "learn.warmup_frames=0"]
    noiseless += ["learn.greedy={weight:0,noiseless:{weight:10,states:400}}"]
    settings = ["learn.critic_geodesic=true", "learn.env_steps=2880", *noiseless]
    cfg = compose_config(*open_room, *settings)
    result = run_learn(cfg, run_dir)
    assert result.env_steps == 2880
    batch = sampled[-1]
    planner = make_planner(cfg.env.waypoints, CellArchive.load(run_dir / "archive").goals)
    for prefix in ((), ("next",)):
        distance = planner.distances(batch[(*prefix, "achieved_goal")], batch["goal_state"])
        features = batch[(*prefix, "geodesic_features")]
        assert torch.allclose(features[:, 0] * planner.diameter, distance, atol=1e-3)
    # the greedy term's states where the noise-free robots went: the features of s alone
    states = visited_states[-1]
    distance = planner.distances(states["achieved_goal"], states["goal_state"])
    assert torch.allclose(states["geodesic_features"][:, 0] * planner.diameter, distance, atol=1e-3)
    assert ("next", "geodesic_features") not in states.keys(True)
    # the saved actor is the plain one: observation and goal code in, action out
    actor_state = torch.load(run_dir / "actor.pt")
    assert all(not key.startswith("module.1") for key in actor_state)


@pytest.mark.parametrize(
    "settings",
    [["learn.geodesic.mode=reward"], ["learn.n_step=3"]],
    ids=["no-potential", "n-step"],
)
def test_a_short_horizon_needs_the_one_step_geodesic_shaping(compose_config, settings):
    short = "learn.geodesic={mode:shaping,heuristic_lambda:0.5}"
    assert config_errors(compose_config("experiment=original", short)) == []
    (error,) = config_errors(compose_config("experiment=original", short, *settings))
    assert "learn.geodesic.heuristic_lambda=0.5 shortens" in error
    assert "needs learn.geodesic.mode=shaping and learn.n_step=1" in error


def test_geodesic_rewards_need_the_envs_archive_graph(compose_config):
    settings = (
        "learn.geodesic={mode:shaping}",
        "learn.critic_geodesic=true",
        "learn.guide={fraction:0.5}",
    )
    for setting in settings:
        (error,) = config_errors(compose_config("experiment=arm", setting))
        name = setting.partition("=")[0]
        assert error == (
            f"{name} uses the archive graph of the env's waypoint settings, but env=arm has no "
            "env.waypoints"
        )


@pytest.mark.parametrize(
    "anneal",
    [[], ["reward=exp", "learn.sigma2_decay={factor:0.5,episodes:32}"]],
    ids=["her", "her-annealed"],
)
def test_n_step_rewards_follow_the_relabelled_goal(
    room_run, open_room, compose_config, tmp_path, monkeypatch, anneal
):
    from agrl.modules import TD3Update
    from agrl.modules.learn.n_step import STEPS_KEY, WINDOW_KEY

    sampled = []
    update = TD3Update.__call__

    def recording_update(self, batch, visited=None):
        sampled.append(
            batch.select("goal_state", WINDOW_KEY, STEPS_KEY, ("next", "reward")).clone()
        )
        return update(self, batch, visited)

    monkeypatch.setattr(TD3Update, "__call__", recording_update)
    run_dir = _copy(room_run, tmp_path)
    settings = ["reward=distance", *anneal, "learn.n_step=4", "learn.gamma=0.9"]
    cfg = compose_config(*open_room, *settings, "learn.env_steps=2880")
    result = run_learn(cfg, run_dir)
    assert result.env_steps == 2880
    batch = sampled[-1]
    steps = batch[STEPS_KEY]
    assert steps.max() == 4 and steps.min() >= 1 and (steps < 4).any()  # cut at episode ends
    window = batch[WINDOW_KEY]
    distance = (window - batch["goal_state"].unsqueeze(-2)).norm(dim=-1)
    # annealed: exp(-d / sigma2) at the last updates' temperature, 100 * 0.5^3 after 96 episodes
    per_step = torch.exp(-distance / 12.5) if anneal else -distance
    ahead = torch.arange(4)
    expected = ((0.9**ahead) * (ahead < steps) * per_step).sum(-1, keepdim=True)
    assert torch.allclose(batch["next", "reward"], expected, atol=1e-4)


def test_geodesic_shaping_of_n_step_transitions_spans_their_steps(
    room_run, open_room, compose_config, tmp_path, monkeypatch
):
    from agrl.factories import make_planner
    from agrl.modules import TD3Update
    from agrl.modules.learn.n_step import STEPS_KEY, WINDOW_KEY

    keys = ["achieved_goal", "goal_state", ("next", "achieved_goal"), WINDOW_KEY, STEPS_KEY]
    sampled = []
    update = TD3Update.__call__

    def recording_update(self, batch, visited=None):
        sampled.append(batch.select(*keys, ("next", "reward")).clone())
        return update(self, batch, visited)

    monkeypatch.setattr(TD3Update, "__call__", recording_update)
    run_dir = _copy(room_run, tmp_path)
    settings = ["reward=distance", "learn.n_step=3", "learn.gamma=0.9"]
    settings += ["learn.geodesic={mode:shaping,scale:50}"]
    cfg = compose_config(*open_room, *settings, "learn.env_steps=2880")
    run_learn(cfg, run_dir)
    batch = sampled[-1]
    planner = make_planner(cfg.env.waypoints, CellArchive.load(run_dir / "archive").goals)
    goal, steps = batch["goal_state"], batch[STEPS_KEY]
    # s_{t+k} is the window's last step
    assert torch.equal(
        batch[WINDOW_KEY][torch.arange(len(steps)), steps.squeeze(-1) - 1],
        batch["next", "achieved_goal"],
    )
    distance = (batch[WINDOW_KEY] - goal.unsqueeze(-2)).norm(dim=-1)
    ahead = torch.arange(3)
    n_step = -((0.9**ahead) * (ahead < steps) * distance).sum(-1, keepdim=True)
    before = -planner.distances(batch["achieved_goal"], goal)[:, None] / 50
    after = -planner.distances(batch["next", "achieved_goal"], goal)[:, None] / 50
    expected = n_step + 0.9**steps * after - before
    assert torch.allclose(batch["next", "reward"], expected, atol=1e-4)


@pytest.mark.parametrize(
    ("setting", "module"),
    [("learn.critic=mrn", "MetricResidualCritic"), ("learn.critic_layer_norm=true", "LayerNorm")],
)
def test_learning_with_the_other_critics_runs_and_resumes(
    room_run, open_room, compose_config, tmp_path, kill_after_first_checkpoint, setting, module
):
    from agrl import learn

    run_dir = _copy(room_run, tmp_path)
    budget = ["learn.env_steps=2880", "learn.checkpoint_every=1920", "learn.eval_every=2880"]
    cfg = compose_config(*open_room, setting, *budget)
    archive = CellArchive.load(run_dir / "archive")
    env = learn.make_train_env(cfg, load_goal_model(run_dir / "goal_model.pt"), archive)
    _, critic = learn.make_actor_critic(cfg, env)
    assert module in {type(m).__name__ for m in critic.modules()}
    revive = kill_after_first_checkpoint()
    with pytest.raises(KeyboardInterrupt):
        run_learn(cfg, run_dir)
    revive()
    cfg.resume = True
    assert run_learn(cfg, run_dir).env_steps == 2880


class _Scalars:
    """A logger that keeps what it is given."""

    def __init__(self) -> None:
        self.logged: list[tuple[str, float, int]] = []

    def log_scalar(self, name: str, value: float, step: int) -> None:
        self.logged.append((name, value, step))


SHORT = ["learn.env_steps=2880", "learn.updates_per_step=0.5", "learn.eval_every=960"]
SHORT += ["learn.checkpoint_every=2880"]


def _assert_trained_alike(run_dir, plain):
    """Both runs' metrics.csv agree on everything but the timings."""
    rows, plain_rows = read_csv(run_dir / "metrics.csv"), read_csv(plain / "metrics.csv")
    deterministic = [k for k in rows[0] if k not in ("seconds", "charts/SPS")]
    assert [[r[k] for k in deterministic] for r in rows] == [
        [r[k] for k in deterministic] for r in plain_rows
    ]


@pytest.fixture(scope="module")
def short_run(room_run, open_room, compose_config, tmp_path_factory):
    """A short run of the room's recipe: what the runs that only add a way of choosing or
    averaging the reported actor must train exactly as."""
    run_dir = _copy(room_run, tmp_path_factory.mktemp("short"))
    run_learn(compose_config(*open_room, *SHORT), run_dir)
    return run_dir


def test_the_actor_best_on_the_validation_targets_is_the_one_reported_and_saved(
    short_run, room_run, open_room, compose_config, tmp_path
):
    from agrl import learn

    plain = short_run
    run_dir = _copy(room_run, tmp_path / "selected")
    cfg = compose_config(*open_room, *SHORT, "learn.selection={every:960}")
    scalars = _Scalars()
    result = run_learn(cfg, run_dir, logger=scalars)

    # validating draws nothing from the training's random streams: the same run otherwise
    _assert_trained_alike(run_dir, plain)
    validation = {step: value for name, value, step in scalars.logged if name == "select/success"}
    assert sorted(validation) == [960, 1920, 2880]
    assert len(set(validation.values())) > 1  # the actor changed: there was something to choose
    chosen = json.loads((run_dir / "eval.json").read_text())["selected"]
    assert chosen["validation_success"] == max(validation.values())
    assert validation[chosen["env_steps"]] == chosen["validation_success"]
    assert (run_dir / "learning_curve.png").stat().st_size > 10_000
    # actor.pt is the chosen actor, and the reported result is its on the held-out targets
    goal_model = load_goal_model(run_dir / "goal_model.pt")
    env = learn.make_train_env(cfg, goal_model, CellArchive.load(run_dir / "archive"))
    actor, _ = learn.make_actor_critic(cfg, env)
    actor.load_state_dict(torch.load(run_dir / "actor.pt"))
    assert Evaluator(cfg, goal_model, waypoints=False)(actor, 0)[0].success == result.success
    selection = learn.ActorSelection(cfg, goal_model, None)
    assert selection.evaluator(actor, 0)[0].success == chosen["validation_success"]
    held_out = Evaluator(cfg, goal_model, waypoints=False).targets
    assert not torch.equal(selection.evaluator.targets, held_out)

    cfg.learn.selection.seed = cfg.learn.eval_seed
    (error,) = config_errors(cfg)
    assert error.startswith("learn.selection.seed=20240101 equals learn.eval_seed")


def test_final_actor_steps_on_the_final_critics_are_validated_for_the_selection(
    short_run, room_run, open_room, compose_config, tmp_path
):
    from agrl import learn

    run_dir = _copy(room_run, tmp_path / "final")
    cfg = compose_config(
        *open_room,
        *SHORT,
        "learn.selection={every:960,final_actor_steps:{steps:30,validate_every:10}}",
    )
    scalars = _Scalars()
    result = run_learn(cfg, run_dir, logger=scalars)

    # the training itself is the plain run's; then three more validations at its end
    _assert_trained_alike(run_dir, short_run)
    steps = [step for name, _, step in scalars.logged if name == "select/success"]
    assert steps == [960, 1920, 2880, 2880, 2880, 2880]
    success = [v for name, v, _ in scalars.logged if name == "select/success"]
    median = [v for name, v, _ in scalars.logged if name == "select/final_distance_median"]
    chosen = json.loads((run_dir / "eval.json").read_text())["selected"]
    best = max(range(len(success)), key=lambda i: (success[i], -median[i]))
    assert chosen["validation_success"] == success[best]
    assert chosen["final_actor_steps"] == 10 * max(0, best - 2)
    goal_model = load_goal_model(run_dir / "goal_model.pt")
    env = learn.make_train_env(cfg, goal_model, CellArchive.load(run_dir / "archive"))
    actor, _ = learn.make_actor_critic(cfg, env)
    actor.load_state_dict(torch.load(run_dir / "actor.pt"))
    assert Evaluator(cfg, goal_model, waypoints=False)(actor, 0)[0].success == result.success
    validated = learn.ActorSelection(cfg, goal_model, None).evaluator(actor, 0)[0]
    assert (validated.success, validated.final_distance_median) == (success[best], median[best])


def test_the_averaged_actor_is_the_one_evaluated_and_saved_and_training_is_unchanged(
    short_run, room_run, open_room, compose_config, tmp_path
):
    from agrl import learn

    plain = short_run
    run_dir = _copy(room_run, tmp_path / "averaged")
    cfg = compose_config(*open_room, *SHORT, "learn.actor_average=0.9")
    result = run_learn(cfg, run_dir)

    train = [k for k in read_csv(run_dir / "metrics.csv")[0] if k.startswith("train/")]
    rows, plain_rows = read_csv(run_dir / "metrics.csv"), read_csv(plain / "metrics.csv")
    assert [[r[k] for k in train] for r in rows] == [[r[k] for k in train] for r in plain_rows]
    saved = torch.load(run_dir / "actor.pt")
    state = torch.load(run_dir / "checkpoints" / "last" / "state.pt", weights_only=False)
    average = {k.removeprefix("module."): v for k, v in state["update"]["averaged_actor"].items()}
    assert all(torch.equal(v, average[k]) for k, v in saved.items())
    assert not all(
        torch.equal(v, t) for v, t in zip(saved.values(), torch.load(plain / "actor.pt").values())
    )
    goal_model = load_goal_model(run_dir / "goal_model.pt")
    env = learn.make_train_env(cfg, goal_model, CellArchive.load(run_dir / "archive"))
    actor, _ = learn.make_actor_critic(cfg, env)
    actor.load_state_dict(saved)
    assert Evaluator(cfg, goal_model, waypoints=False)(actor, 0)[0].success == result.success

    # learn.actor_lr_end anneals over the actor steps that such a run takes
    steps = learn.actor_steps(cfg, env)
    assert steps * cfg.learn.policy_delay == int(float(rows[-1]["updates"])) > 0
    cfg.learn.actor_lr_end = 1e-4
    assert learn.make_agent(cfg, env, goal_model).update._actor_lr_schedule.total_iters == steps
    cfg.learn.actor_lr_end = 1.0
    (error,) = config_errors(cfg)
    assert error.startswith("learn.actor_lr_end=1.0 anneals the actor's rate down")
