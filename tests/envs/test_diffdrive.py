import math

import numpy as np
import pytest
import torch
from scipy.spatial import cKDTree
from tensordict import TensorDict
from torchrl.envs.utils import check_env_specs

from agrl.envs import DiffDriveEnv
from agrl.envs.plotting import save_trajectories_png


@pytest.mark.parametrize("num_envs", [1, 64])
@pytest.mark.parametrize("lasers", [0, 6])
@pytest.mark.parametrize("action", ["wheels", "dv"])
def test_check_env_specs(num_envs, lasers, action):
    check_env_specs(DiffDriveEnv(num_envs=num_envs, lasers=lasers, action=action, seed=0))


def test_observation_and_keys_at_start():
    td = DiffDriveEnv(num_envs=3).reset()
    assert td["observation"].shape == (3, 4)
    assert torch.allclose(td["observation"][0], torch.tensor([500 / 600, 500 / 600, 1.0, 0.0]))
    assert torch.equal(td["achieved_goal"], torch.full((3, 2), 500.0))
    assert td["observation"].dtype == torch.float32


def test_kinematics_straight_turn_and_time_limit():
    env = DiffDriveEnv(num_envs=2, max_steps=3)
    td = env.reset()
    td["action"] = torch.tensor([[1.0, 1.0], [-1.0, 1.0]])
    td = env.step(td)["next"]
    # full speed: 5 moves of 1 unit; turning in place: 5 * 2 / 40 rad
    assert torch.allclose(td["state"][0], torch.tensor([505.0, 500.0, 0.0]))
    assert torch.allclose(td["state"][1], torch.tensor([500.0, 500.0, 0.25]))
    for _ in range(2):
        assert not td["truncated"].any()
        td["action"] = torch.zeros(2, 2)
        td = env.step(td)["next"]
    assert td["truncated"].all() and td["done"].all() and not td["terminated"].any()


@pytest.mark.parametrize(
    ("action", "turn_per_step", "travel_per_step"),
    # wheels: (v_r - v_l) / 40 per move, 5 moves; dv: (v_l, v_r) = (pi turn + speed,
    # -pi turn + speed), so a full turn is 5 * 2 pi / 40 = pi / 4 rad, clockwise.
    [("wheels", 0.25, 5.0), ("dv", -math.pi / 4, 5.0)],
)
def test_the_turn_and_travel_of_one_step_in_each_action_mode(
    action, turn_per_step, travel_per_step
):
    env = DiffDriveEnv(num_envs=3, action=action)
    assert env.action_mode == action
    td = env.reset()
    full_turn = [-1.0, 1.0] if action == "wheels" else [1.0, 0.0]
    full_ahead = [1.0, 1.0] if action == "wheels" else [0.0, 1.0]
    full_back = [-1.0, -1.0] if action == "wheels" else [0.0, -1.0]
    td["action"] = torch.tensor([full_turn, full_ahead, full_back])
    state = env.step(td)["next", "state"]
    assert torch.allclose(state[0], torch.tensor([500.0, 500.0, turn_per_step]))
    assert torch.allclose(state[1], torch.tensor([500.0 + travel_per_step, 500.0, 0.0]))
    assert torch.allclose(state[2], torch.tensor([500.0 - travel_per_step, 500.0, 0.0]))


def test_a_u_turn_takes_4_steps_in_dv_mode_and_13_with_wheels():
    for action, turn, steps in (("dv", [1.0, 0.0], 4), ("wheels", [1.0, -1.0], 13)):
        env = DiffDriveEnv(num_envs=1, action=action)
        td = env.reset()
        for _ in range(steps - 1):
            td["action"] = torch.tensor([turn])
            td = env.step(td)["next"]
            assert td["state"][0, 2].abs() < math.pi - 1e-3
        td["action"] = torch.tensor([turn])
        assert env.step(td)["next", "state"][0, 2].abs() >= math.pi - 1e-3 - 0.25


def test_an_unknown_action_mode_is_a_clear_error():
    with pytest.raises(ValueError, match="action must be one of"):
        DiffDriveEnv(action="joystick")


def _boundary_obstacle_points(env: DiffDriveEnv) -> np.ndarray:
    obstacles = env.grid.obstacles
    free = ~obstacles
    neighbour_free = np.zeros_like(free)
    neighbour_free[1:] |= free[:-1]
    neighbour_free[:-1] |= free[1:]
    neighbour_free[:, 1:] |= free[:, :-1]
    neighbour_free[:, :-1] |= free[:, 1:]
    rows, cols = np.nonzero(obstacles & neighbour_free)
    return np.stack((cols, rows), axis=-1)


@pytest.mark.parametrize("map_name", ["dots", "maze"])
@pytest.mark.parametrize("action", ["wheels", "dv"])
def test_walls_are_never_crossed_over_1e5_random_steps(map_name, action):
    env = DiffDriveEnv(num_envs=1000, map=map_name, max_steps=100, action=action, seed=1)
    generator = torch.Generator().manual_seed(1)
    # start all over the reachable space so that many robots meet walls
    xy = env.sample_valid_goals(1000, generator)
    theta = torch.rand(1000, 1, generator=generator) * 6.28 - 3.14
    start = TensorDict({"state": torch.cat((xy, theta), -1)}, batch_size=[1000])
    td = env.reset(start, set_state=True)
    rollout = env.rollout(100, tensordict=td, auto_reset=False, break_when_any_done=False)
    positions = rollout["next", "achieved_goal"].reshape(-1, 2).numpy()
    assert len(positions) == 100_000
    distance, _ = cKDTree(_boundary_obstacle_points(env)).query(positions)
    assert distance.min() >= 10.0
    # the robots did move, and hundreds of steps ended against a wall
    assert np.ptp(positions, axis=0).max() > 25
    assert (distance < 11.0).sum() > 100


def test_a_robot_driving_into_a_wall_stops_at_it():
    env = DiffDriveEnv(num_envs=1)
    td = env.reset()
    for _ in range(40):
        td["action"] = torch.ones(1, 2)
        td = env.step(td)["next"]
    x = td["state"][0, 0].item()
    assert 553.0 - 1.0 <= x < 554.0  # the wall pixel is x=564, radius 10


@pytest.mark.parametrize("sticky_walls", [True, False])
def test_a_blocked_move_keeps_the_heading_only_with_sticky_walls(sticky_walls):
    env = DiffDriveEnv(num_envs=1, action="dv", sticky_walls=sticky_walls)
    td = env.reset()
    for _ in range(15):  # up to the wall at x=564, facing it
        td["action"] = torch.tensor([[0.0, 1.0]])
        td = env.step(td)["next"]
    assert td["state"][0].tolist() == [552.0, 500.0, 0.0]  # the cell x in [553, 554) is blocked
    td["action"] = torch.tensor([[0.1, 1.0]])  # a slight turn while pushing forward
    x, _, heading = env.step(td)["next", "state"][0].tolist()
    assert x < 553.0
    full_turn = -5 * 0.1 * math.pi / 20.0  # five moves of the DV controller
    if sticky_walls:  # the first move fits in the free cell; the four blocked ones do not turn
        assert heading == pytest.approx(full_turn / 5, abs=1e-5)
    else:
        assert heading == pytest.approx(full_turn, abs=1e-5)


def test_set_state_round_trip_and_partial_reset():
    env = DiffDriveEnv(num_envs=4)
    states = torch.tensor(
        [[300.0, 300.0, 0.5], [500.0, 450.0, -1.0], [60.0, 500.0, 3.0], [250.0, 100.0, 0.0]]
    )
    td = env.reset(TensorDict({"state": states}, batch_size=[4]), set_state=True)
    assert torch.equal(td["state"], states)
    assert torch.equal(td["achieved_goal"], states[:, :2])
    assert (td["step_count"] == 0).all()
    # stepping from a restored state equals stepping from the same state reached by stepping
    td["action"] = torch.tensor([[0.3, 0.9]] * 4)
    after = env.step(td)["next"]["state"].clone()
    again = env.reset(TensorDict({"state": states}, batch_size=[4]), set_state=True)
    again["action"] = td["action"]
    assert torch.equal(env.step(again)["next"]["state"], after)
    # partial reset: only robot 1 goes back to the start
    moved = env.step(td)["next"]
    moved["_reset"] = torch.tensor([[False], [True], [False], [False]])
    reset = env.reset(moved)
    assert torch.equal(reset["state"][1], torch.tensor([500.0, 500.0, 0.0]))
    assert torch.equal(reset["state"][[0, 2, 3]], after[[0, 2, 3]])
    assert reset["step_count"][1].item() == 0 and reset["step_count"][0].item() == 1


def test_seeded_determinism():
    def trajectory(seed):
        env = DiffDriveEnv(num_envs=8, seed=seed)
        return env.rollout(50, break_when_any_done=False)["next", "state"]

    assert torch.equal(trajectory(3), trajectory(3))
    assert not torch.equal(trajectory(3), trajectory(4))


def test_valid_goal_sampler_only_returns_reachable_free_positions():
    env = DiffDriveEnv(num_envs=1)
    goals = env.sample_valid_goals(20_000, torch.Generator().manual_seed(0))
    assert goals.shape == (20_000, 2)
    assert env.is_valid_goal(goals).all()
    cells = goals.long().numpy()
    assert env.grid.reachable[cells[:, 1], cells[:, 0]].all()
    # spread over the whole free space: most coverage bins are hit
    covered = torch.unique(env.coverage_cells(goals))
    assert (covered >= 0).all() and len(covered) > 0.95 * env.num_coverage_cells
    again = env.sample_valid_goals(20_000, torch.Generator().manual_seed(0))
    assert torch.equal(again, goals)


def test_invalid_goals_and_uniform_states():
    env = DiffDriveEnv(num_envs=1)
    goals = torch.tensor([[126.0, 105.0], [500.0, 500.0], [-5.0, 10.0], [float("nan"), 3.0]])
    assert env.is_valid_goal(goals).tolist() == [False, True, False, False]
    assert env.coverage_cells(goals).tolist()[0] == -1
    uniform = env.sample_uniform_states(5000, torch.Generator().manual_seed(0))
    assert set(uniform.keys()) >= set(env.state_spec.keys())
    invalid = 1 - env.is_valid_goal(uniform["achieved_goal"]).float().mean()
    assert invalid > 0.4  # the baseline's flaw: many uniform states are inside obstacles


def test_bad_actions_are_clear_errors():
    env = DiffDriveEnv(num_envs=2)
    td = env.reset()
    td["action"] = torch.zeros(2, 2)
    td["action"][0, 0] = float("nan")
    with pytest.raises(ValueError, match="NaN"):
        env.step(td)
    bad = env.reset()
    bad["action"] = torch.zeros(2, 3)
    with pytest.raises(ValueError, match="shape"):
        env.step(bad)


def test_bad_set_state_and_options_are_clear_errors():
    env = DiffDriveEnv(num_envs=1)
    inside = TensorDict({"state": torch.tensor([[126.0, 105.0, 0.0]])}, batch_size=[1])
    with pytest.raises(ValueError, match="inside an obstacle"):
        env.reset(inside, set_state=True)
    with pytest.raises(ValueError, match="needs the robot poses"):
        env.reset(TensorDict({}, batch_size=[1]), set_state=True)
    with pytest.raises(ValueError, match="unknown|neither"):
        DiffDriveEnv(map="nowhere")
    with pytest.raises(ValueError, match="start pose"):
        DiffDriveEnv(start=(126, 105, 0))


def test_lasers_measure_the_distance_to_the_wall():
    env = DiffDriveEnv(num_envs=1, lasers=1, laser_range=100.0)
    reading = env.reset()["observation"][0, 4].item() * 100.0
    assert reading == pytest.approx(64.0, abs=1.0)  # x=500 facing the wall pixel at x=564
    far = DiffDriveEnv(num_envs=1, lasers=3, laser_fov=90, laser_range=30.0)
    assert torch.allclose(far.reset()["observation"][0, 4:], torch.ones(3))


def test_render_and_trajectory_png(tmp_path):
    env = DiffDriveEnv(num_envs=4)
    rollout = env.rollout(30, break_when_any_done=False)
    frame = env.render(goals=torch.tensor([[100.0, 500.0]]))
    assert frame.shape == (600, 600, 3) and frame.dtype == np.uint8
    path = save_trajectories_png(
        tmp_path / "trajectories.png", env, rollout["next", "achieved_goal"], goals=torch.rand(4, 2)
    )
    assert path.stat().st_size > 1000


def test_heading_stays_wrapped():
    env = DiffDriveEnv(num_envs=1)
    td = env.reset()
    for _ in range(100):
        td["action"] = torch.tensor([[-1.0, 1.0]])
        td = env.step(td)["next"]
    assert -math.pi <= td["state"][0, 2].item() < math.pi


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
def test_runs_on_cuda():
    env = DiffDriveEnv(num_envs=16, device="cuda")
    check_env_specs(env)
    assert env.rollout(5)["next", "state"].device.type == "cuda"


def test_start_states_must_be_valid_poses():
    env = DiffDriveEnv(num_envs=64)
    poses = torch.tensor([[100.0, 100.0, 0.0], [300.0, 300.0, 1.0], [float("nan"), 5.0, 0.0]])
    valid = env.is_valid_state(poses)
    assert valid.tolist() == [False, True, False]  # (100, 100) lies in a dots obstacle
    env.set_start_states(poses[valid])
    starts = env.reset()["state"]
    assert (starts[:, None] == poses[valid][None]).all(-1).any(-1).all()
    with pytest.raises(ValueError, match="is not free"):
        env.set_start_states(poses)


def test_pinned_robots_start_from_the_start_pose():
    env = DiffDriveEnv(num_envs=8)
    start = env.reset()["state"][0].clone()
    pose = torch.tensor([[300.0, 300.0, 1.0]])
    env.set_start_states(pose, pinned=3)
    for _ in range(3):
        starts = env.reset()["state"]
        assert (starts[:3] == start).all() and (starts[3:] == pose).all()
    with pytest.raises(ValueError, match="pinned must be in"):
        env.set_start_states(pose, pinned=9)
